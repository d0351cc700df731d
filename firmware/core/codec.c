/* codec.c - CRC-16, COBS and the message payloads of protocol/SPEC.md (2, 3, 4). */
#include "codec.h"

#include <string.h>

/* ---- CRC-16/CCITT-FALSE (SPEC 2.3) --------------------------------------- */
/* One byte of CRC-16/CCITT-FALSE.  A board may supply its own step with -DRH_CRC16_BYTE=fn, a
 * function (uint16_t crc, uint8_t byte) -> uint16_t computing the same MSB-first 0x1021 step
 * (the AVR build uses avr-libc's hand-written _crc_xmodem_update from <util/crc16.h>). */
#ifdef RH_CRC16_BYTE
#define crc16_byte(crc, b) RH_CRC16_BYTE((crc), (b))
#else
static uint16_t crc16_byte(uint16_t crc, uint8_t b) {
    /* The bitwise loop of SPEC 2.7 folded into one step per byte (poly 0x1021). */
    uint8_t x = (uint8_t)((crc >> 8) ^ b);
    x ^= (uint8_t)(x >> 4);
    return (uint16_t)((crc << 8) ^ ((uint16_t)x << 12) ^ ((uint16_t)x << 5) ^ (uint16_t)x);
}
#endif

uint16_t rh_crc16_update(uint16_t crc, const uint8_t *p, uint16_t n) {
    while (n--) crc = crc16_byte(crc, *p++);
    return crc;
}

uint16_t rh_crc16(const uint8_t *p, uint16_t n) { return rh_crc16_update(0xFFFFu, p, n); }

/* ---- COBS (SPEC 2.5) ------------------------------------------------------ */
uint16_t rh_cobs_encode(const uint8_t *src, uint16_t n, uint8_t *dst) {
    uint16_t code_pos = 0, out = 1, i;
    uint8_t code = 1;
    for (i = 0; i < n; i++) {
        if (src[i] == 0) {
            dst[code_pos] = code;
            code_pos = out++;
            code = 1;
        } else {
            dst[out++] = src[i];
            code++;
            /* A run of 254 non-zero bytes is a block of its own; the empty block after it
             * is written only if more data follows (the exception of SPEC 2.5). */
            if (code == 0xFF && i + 1u < n) {
                dst[code_pos] = code;
                code_pos = out++;
                code = 1;
            }
        }
    }
    dst[code_pos] = code;
    return out;
}

int16_t rh_cobs_decode(const uint8_t *src, uint16_t n, uint8_t *dst) {
    uint16_t i = 0, o = 0;
    while (i < n) {
        uint8_t c = src[i++];
        uint8_t k;
        if (c == 0 || (uint16_t)(i + c - 1u) > n) return -1;
        for (k = 1; k < c; k++) dst[o++] = src[i++];
        if (c != 0xFF && i < n) dst[o++] = 0;
    }
    return (int16_t)o;
}

/* ---- types (SPEC 4.0) ------------------------------------------------------ */
uint8_t rh_type_known(uint8_t t) {
    switch (t) {
    case RH_T_HELLO: case RH_T_CONFIGURE: case RH_T_ENABLE: case RH_T_DISABLE:
    case RH_T_SET_VOLTAGES: case RH_T_STOP: case RH_T_CLEAR: case RH_T_PING:
    case RH_T_INFO: case RH_T_PONG: case RH_T_TELEMETRY: case RH_T_ACK: case RH_T_NAK: case RH_T_EVENT:
        return 1;
    default:
        return 0;
    }
}

uint8_t rh_type_host_to_device(uint8_t t) { return (uint8_t)(t < 0x80u && rh_type_known(t)); }

/* ---- pack ------------------------------------------------------------------ */
static void put_name(uint8_t *p, const char *name, uint8_t width) {
    uint8_t i, end = 0;
    for (i = 0; i < width; i++) {
        if (!end && name[i] == '\0') end = 1;
        p[i] = end ? 0u : (uint8_t)name[i];
    }
}

static void get_name(char *name, const uint8_t *p, uint8_t width) { memcpy(name, p, width); }

int16_t rh_payload_pack(const rh_msg_t *m, uint8_t *o) {
    uint16_t i, n;
    switch (m->type) {
    case RH_T_ENABLE: case RH_T_DISABLE: case RH_T_STOP: case RH_T_CLEAR:
        return 0;
    case RH_T_HELLO:
        o[0] = m->u.hello.proto_major;
        o[1] = m->u.hello.proto_minor;
        return 2;
    case RH_T_CONFIGURE:
        rh_put16(o, m->u.configure.telemetry_rate_hz);
        rh_put16(o + 2, m->u.configure.watchdog_ms);
        return 4;
    case RH_T_SET_VOLTAGES: {
        const rh_set_voltages_t *s = &m->u.set_voltages;
        if (s->n < 1u || s->n > RH_CAP_SV) return -1;
        rh_put32(o, s->telemetry_seq);
        for (i = 0; i < s->n; i++) rh_put16(o + 4 + 2 * i, (uint16_t)s->voltages_mv[i]);
        return (int16_t)(4 + 2 * s->n);
    }
    case RH_T_PING:
        rh_put32(o, m->u.ping.token);
        return 4;
    case RH_T_INFO: {
        const rh_info_t *f = &m->u.info;
        uint8_t *p;
        if (f->n_rates < 1u || f->n_rates > RH_CAP_RATES || f->n_motors < 1u || f->n_motors > RH_CAP_MOTORS ||
            f->n_cells > RH_CAP_CELLS)
            return -1;
        n = (uint16_t)(27u + 2u * f->n_rates + 12u * f->n_motors + 12u * f->n_cells);
        if (n > CFG_MAX_PAYLOAD) return -1;
        o[0] = f->proto_major; o[1] = f->proto_minor; o[2] = f->device_kind; o[3] = f->flags;
        o[4] = f->firmware[0]; o[5] = f->firmware[1]; o[6] = f->firmware[2]; o[7] = 0; /* reserved */
        put_name(o + 8, f->serial, 12);
        rh_put16(o + 20, f->voltage_limit_mv);
        rh_put16(o + 22, f->watchdog_default_ms);
        o[24] = f->n_rates;
        p = o + 25;
        for (i = 0; i < f->n_rates; i++, p += 2) rh_put16(p, f->rates_hz[i]);
        *p++ = f->n_motors;
        for (i = 0; i < f->n_motors; i++, p += 12) {
            put_name(p, f->motors[i].name, 8);
            rh_put32(p + 8, f->motors[i].counts_per_rad_milli);
        }
        *p++ = f->n_cells;
        for (i = 0; i < f->n_cells; i++, p += 12) {
            put_name(p, f->cells[i].name, 6);
            rh_put32(p + 6, f->cells[i].counts_per_gram_milli);
            rh_put16(p + 10, f->cells[i].range_g);
        }
        return (int16_t)n;
    }
    case RH_T_PONG:
        rh_put32(o, m->u.pong.token);
        rh_put32(o + 4, m->u.pong.device_time_us);
        return 8;
    case RH_T_TELEMETRY: {
        const rh_telemetry_t *t = &m->u.telemetry;
        uint8_t *p;
        if (t->n_motors > RH_CAP_MOTORS || t->n_cells > RH_CAP_CELLS) return -1;
        n = (uint16_t)(26u + 6u * t->n_motors + 2u * t->n_cells);
        rh_put32(o, t->device_time_us);
        rh_put32(o + 4, t->telemetry_seq);
        rh_put32(o + 8, t->applied_seq);
        rh_put32(o + 12, t->turnaround_us);
        rh_put16(o + 16, t->status);
        rh_put16(o + 18, t->rx_errors);
        rh_put16(o + 20, t->limits);
        o[22] = t->state; o[23] = t->fault; o[24] = t->n_motors; o[25] = t->n_cells;
        p = o + 26;
        for (i = 0; i < t->n_motors; i++, p += 4) rh_put32(p, (uint32_t)t->encoder_counts[i]);
        for (i = 0; i < t->n_motors; i++, p += 2) rh_put16(p, (uint16_t)t->applied_mv[i]);
        for (i = 0; i < t->n_cells; i++, p += 2) rh_put16(p, (uint16_t)t->cell_raw[i]);
        return (int16_t)n;
    }
    case RH_T_ACK:
        o[0] = m->u.ack.acked_type;
        rh_put16(o + 1, m->u.ack.acked_seq);
        return 3;
    case RH_T_NAK:
        o[0] = m->u.nak.rejected_type;
        rh_put16(o + 1, m->u.nak.rejected_seq);
        o[3] = m->u.nak.code;
        return 4;
    case RH_T_EVENT:
        o[0] = m->u.event.code; o[1] = m->u.event.severity; o[2] = m->u.event.state; o[3] = m->u.event.arg;
        rh_put32(o + 4, m->u.event.device_time_us);
        rh_put32(o + 8, m->u.event.value);
        return 12;
    default:
        return -1;
    }
}

/* ---- unpack ---------------------------------------------------------------- */
static uint8_t exact(uint16_t n, uint16_t want) { return n == want ? RH_UNPACK_OK : RH_UNPACK_LENGTH; }

uint8_t rh_payload_unpack(uint8_t type, const uint8_t *p, uint16_t n, rh_msg_t *m) {
    uint16_t i;
    m->type = type;
    switch (type) {
    case RH_T_ENABLE: case RH_T_DISABLE: case RH_T_STOP: case RH_T_CLEAR:
        return exact(n, 0);
    case RH_T_HELLO:
        if (n != 2) return RH_UNPACK_LENGTH;
        m->u.hello.proto_major = p[0];
        m->u.hello.proto_minor = p[1];
        return RH_UNPACK_OK;
    case RH_T_CONFIGURE:
        if (n != 4) return RH_UNPACK_LENGTH;
        m->u.configure.telemetry_rate_hz = rh_get16(p);
        m->u.configure.watchdog_ms = rh_get16(p + 2);
        return RH_UNPACK_OK;
    case RH_T_SET_VOLTAGES: {
        rh_set_voltages_t *s = &m->u.set_voltages;
        uint16_t k;
        if (n < 6u || (n & 1u) || (k = (uint16_t)((n - 4u) / 2u)) > RH_CAP_SV) return RH_UNPACK_LENGTH;
        s->telemetry_seq = rh_get32(p);
        s->n = (uint8_t)k;
        for (i = 0; i < k; i++) s->voltages_mv[i] = (int16_t)rh_get16(p + 4 + 2 * i);
        return RH_UNPACK_OK;
    }
    case RH_T_PING:
        if (n != 4) return RH_UNPACK_LENGTH;
        m->u.ping.token = rh_get32(p);
        return RH_UNPACK_OK;
    case RH_T_INFO: {
        rh_info_t *f = &m->u.info;
        uint16_t off, nr, nm, nc;
        /* the size must fit the counts (else `length`); counts beyond the capacities: RH_UNPACK_RANGE */
        if (n < 27u) return RH_UNPACK_LENGTH;
        nr = p[24];
        off = (uint16_t)(25u + 2u * nr);
        if (n < off + 2u) return RH_UNPACK_LENGTH;
        nm = p[off];
        off = (uint16_t)(off + 1u + 12u * nm);
        if (n < off + 1u) return RH_UNPACK_LENGTH;
        nc = p[off];
        if (n != off + 1u + 12u * nc) return RH_UNPACK_LENGTH;
        if (nr > RH_CAP_RATES || nm > RH_CAP_MOTORS || nc > RH_CAP_CELLS) return RH_UNPACK_RANGE;
        f->n_rates = (uint8_t)nr;
        f->n_motors = (uint8_t)nm;
        f->n_cells = (uint8_t)nc;
        f->proto_major = p[0]; f->proto_minor = p[1]; f->device_kind = p[2]; f->flags = p[3];
        f->firmware[0] = p[4]; f->firmware[1] = p[5]; f->firmware[2] = p[6]; f->reserved = p[7];
        get_name(f->serial, p + 8, 12);
        f->voltage_limit_mv = rh_get16(p + 20);
        f->watchdog_default_ms = rh_get16(p + 22);
        for (i = 0; i < f->n_rates; i++) f->rates_hz[i] = rh_get16(p + 25 + 2 * i);
        off = (uint16_t)(26u + 2u * f->n_rates);
        for (i = 0; i < f->n_motors; i++, off += 12) {
            get_name(f->motors[i].name, p + off, 8);
            f->motors[i].counts_per_rad_milli = rh_get32(p + off + 8);
        }
        off++;
        for (i = 0; i < f->n_cells; i++, off += 12) {
            get_name(f->cells[i].name, p + off, 6);
            f->cells[i].counts_per_gram_milli = rh_get32(p + off + 6);
            f->cells[i].range_g = rh_get16(p + off + 10);
        }
        return RH_UNPACK_OK;
    }
    case RH_T_PONG:
        if (n != 8) return RH_UNPACK_LENGTH;
        m->u.pong.token = rh_get32(p);
        m->u.pong.device_time_us = rh_get32(p + 4);
        return RH_UNPACK_OK;
    case RH_T_TELEMETRY: {
        rh_telemetry_t *t = &m->u.telemetry;
        const uint8_t *q;
        if (n < 26u) return RH_UNPACK_LENGTH;
        t->n_motors = p[24];
        t->n_cells = p[25];
        if (t->n_motors > RH_CAP_MOTORS || t->n_cells > RH_CAP_CELLS ||
            n != 26u + 6u * t->n_motors + 2u * t->n_cells)
            return RH_UNPACK_LENGTH;
        t->device_time_us = rh_get32(p);
        t->telemetry_seq = rh_get32(p + 4);
        t->applied_seq = rh_get32(p + 8);
        t->turnaround_us = rh_get32(p + 12);
        t->status = rh_get16(p + 16);
        t->rx_errors = rh_get16(p + 18);
        t->limits = rh_get16(p + 20);
        t->state = p[22];
        t->fault = p[23];
        q = p + 26;
        for (i = 0; i < t->n_motors; i++, q += 4) t->encoder_counts[i] = (int32_t)rh_get32(q);
        for (i = 0; i < t->n_motors; i++, q += 2) t->applied_mv[i] = (int16_t)rh_get16(q);
        for (i = 0; i < t->n_cells; i++, q += 2) t->cell_raw[i] = (int16_t)rh_get16(q);
        return RH_UNPACK_OK;
    }
    case RH_T_ACK:
        if (n != 3) return RH_UNPACK_LENGTH;
        m->u.ack.acked_type = p[0];
        m->u.ack.acked_seq = rh_get16(p + 1);
        return RH_UNPACK_OK;
    case RH_T_NAK:
        if (n != 4) return RH_UNPACK_LENGTH;
        m->u.nak.rejected_type = p[0];
        m->u.nak.rejected_seq = rh_get16(p + 1);
        m->u.nak.code = p[3];
        return RH_UNPACK_OK;
    case RH_T_EVENT:
        if (n != 12) return RH_UNPACK_LENGTH;
        m->u.event.code = p[0]; m->u.event.severity = p[1]; m->u.event.state = p[2]; m->u.event.arg = p[3];
        m->u.event.device_time_us = rh_get32(p + 4);
        m->u.event.value = rh_get32(p + 8);
        return RH_UNPACK_OK;
    default:
        return RH_UNPACK_UNKNOWN;
    }
}

/* ---- frames (SPEC 2.1) ------------------------------------------------------ */
/* COBS encoding one byte at a time (the rules of rh_cobs_encode), for the single pass below. */
typedef struct {
    uint8_t *dst;
    uint16_t code_pos, out;
    uint8_t code;
} cobs_out_t;

static void cobs_put(cobs_out_t *e, uint8_t b, uint8_t more) {
    if (b == 0) {
        e->dst[e->code_pos] = e->code;
        e->code_pos = e->out++;
        e->code = 1;
        return;
    }
    e->dst[e->out++] = b;
    if (++e->code == 0xFF && more) { /* a 254-byte run is a block; the empty one after it only if data follows */
        e->dst[e->code_pos] = e->code;
        e->code_pos = e->out++;
        e->code = 1;
    }
}

uint16_t rh_frame_finish(uint8_t *raw, uint8_t type, uint16_t seq, uint16_t payload_len, uint8_t *wire) {
    uint16_t n, crc = 0xFFFFu, i;
    cobs_out_t e;
    if (payload_len > CFG_MAX_PAYLOAD) return 0;
    raw[0] = CFG_PROTO_MAJOR;
    raw[1] = type;
    rh_put16(raw + 2, seq);
    n = (uint16_t)(CFG_HEADER_BYTES + payload_len);
    /* One pass: CRC and COBS together over header | payload, then the CRC bytes themselves. */
    e.dst = wire;
    e.code_pos = 0;
    e.out = 1;
    e.code = 1;
    for (i = 0; i < n; i++) {
        uint8_t b = raw[i];
        crc = crc16_byte(crc, b);
        cobs_put(&e, b, 1);
    }
    rh_put16(raw + n, crc);
    cobs_put(&e, (uint8_t)crc, 1);
    cobs_put(&e, (uint8_t)(crc >> 8), 0);
    wire[e.code_pos] = e.code;
    wire[e.out] = 0;
    return (uint16_t)(e.out + 1u);
}

int16_t rh_cobs_decode_crc(uint8_t *buf, uint16_t n, uint8_t *crc_ok) {
    /* rh_cobs_decode in place, with the CRC of all but the last two decoded bytes kept on the way
     * (a two-byte delay line), compared with those two bytes (little-endian) at the end. */
    uint16_t i = 0, o = 0, crc = 0xFFFFu;
    uint8_t d0 = 0, d1 = 0; /* the two latest decoded bytes, not yet in the CRC */
    while (i < n) {
        uint8_t c = buf[i++], k;
        if (c == 0 || (uint16_t)(i + c - 1u) > n) return -1;
        for (k = 1; k <= c; k++) {
            uint8_t b;
            if (k < c) {
                b = buf[i++];
            } else if (c != 0xFF && i < n) {
                b = 0;
            } else {
                break;
            }
            if (o >= 2) crc = crc16_byte(crc, d0);
            d0 = d1;
            d1 = b;
            buf[o++] = b;
        }
    }
    *crc_ok = (uint8_t)(o >= 2 && crc == (uint16_t)(d0 | ((uint16_t)d1 << 8)));
    return (int16_t)o;
}

uint16_t rh_encode(const rh_msg_t *m, uint16_t seq, uint8_t *wire) {
    static uint8_t raw[CFG_MAX_RAW];
    int16_t n = rh_payload_pack(m, raw + CFG_HEADER_BYTES);
    if (n < 0) return 0;
    return rh_frame_finish(raw, m->type, seq, (uint16_t)n, wire);
}
