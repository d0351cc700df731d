/* rx.c - streaming receiver (SPEC 2.5 pseudo-code, 3.2 sequence rule, 6.6 reasons). */
#include "rx.h"

#include <string.h>

void rh_rx_init(rh_rx_t *rx, uint8_t accept, uint8_t track_seq) {
    memset(rx, 0, sizeof *rx);
    rx->accept = accept;
    rx->track_seq = track_seq;
    rx->expect_motors = rx->expect_cells = 0xFFu;
}

void rh_rx_expect_counts(rh_rx_t *rx, uint8_t n_motors, uint8_t n_cells) {
    rx->expect_motors = n_motors;
    rx->expect_cells = n_cells;
}

/* SPEC 6.7 (host side): an INFO or TELEMETRY that decodes but describes nothing usable. */
static uint8_t out_of_range(const rh_msg_t *m) {
    uint8_t i;
    if (m->type == RH_T_TELEMETRY) return (uint8_t)(m->u.telemetry.state > 4u || m->u.telemetry.fault > 3u);
    if (m->type != RH_T_INFO) return 0;
    if (m->u.info.n_rates == 0 || m->u.info.n_motors == 0 || m->u.info.n_motors > 8u ||
        m->u.info.voltage_limit_mv == 0)
        return 1;
    for (i = 0; i < m->u.info.n_rates; i++)
        if (m->u.info.rates_hz[i] == 0) return 1;
    for (i = 0; i < m->u.info.n_motors; i++)
        if (m->u.info.motors[i].counts_per_rad_milli == 0) return 1;
    for (i = 0; i < m->u.info.n_cells; i++)
        if (m->u.info.cells[i].counts_per_gram_milli == 0) return 1;
    return 0;
}

void rh_rx_reset_sequence(rh_rx_t *rx) {
    rx->has_last = 0;
    rx->stale_run = 0;
}

uint32_t rh_rx_rejected_total(const rh_rx_t *rx) {
    uint32_t s = 0;
    uint8_t i;
    for (i = 0; i < RH_REJ_COUNT; i++) s += rx->rejected[i];
    return s;
}

static uint8_t reject(rh_rx_t *rx, uint8_t reason) {
    rx->rejected[reason]++;
    rx->reason = reason;
    return RH_RX_REJECTED;
}

static uint8_t accepts(const rh_rx_t *rx, uint8_t type) {
    if (rx->accept == RH_ACCEPT_ANY) return rh_type_known(type);
    if (rx->accept == RH_ACCEPT_DEVICE) return rh_type_host_to_device(type);
    return (uint8_t)(type >= 0x80u && rh_type_known(type));
}

/* A complete body (without its delimiter) in rx->buf. */
static uint8_t frame_done(rh_rx_t *rx) {
    int16_t n;
    uint8_t type, st, crc_ok;
    uint16_t seq;
    if (rx->len == 0) {
        rx->rejected[RH_REJ_EMPTY]++;
        return RH_RX_NONE;
    }
    n = rh_cobs_decode_crc(rx->buf, rx->len, &crc_ok); /* in place, CRC in the same pass */
    rx->len = 0;
    if (n < 0) {
        rx->rejected[RH_REJ_COBS]++;
        return RH_RX_NONE;
    }
    if (n < (int16_t)CFG_MIN_RAW) {
        rx->rejected[RH_REJ_SHORT]++;
        return RH_RX_NONE;
    }
    if (!crc_ok) {
        rx->rejected[RH_REJ_CRC]++;
        return RH_RX_NONE;
    }
    type = rx->buf[1];
    seq = rh_get16(rx->buf + 2);
    rx->type = type;
    rx->seq = seq;
    if (rx->buf[0] != CFG_PROTO_MAJOR) return reject(rx, RH_REJ_VERSION);
    rx->valid++; /* a valid frame from here on, whatever its fate (SPEC 1.1, 5.2) */
    if (!accepts(rx, type)) return reject(rx, rh_type_known(type) ? RH_REJ_DIRECTION : RH_REJ_UNKNOWN);
    st = rh_payload_unpack(type, rx->buf + CFG_HEADER_BYTES, (uint16_t)(n - (int16_t)(CFG_HEADER_BYTES + CFG_CRC_BYTES)),
                           &rx->msg);
    if (st != RH_UNPACK_OK) {
        /* n_motors 0 or > the capacity: the layout can hold it, the host's range rule refuses it */
        if (rx->accept != RH_ACCEPT_DEVICE && type == RH_T_INFO && st == RH_UNPACK_RANGE) {
            rx->rejected[RH_REJ_RANGE]++;
            return RH_RX_NONE;
        }
        return reject(rx, RH_REJ_LENGTH);
    }
    if (rx->accept != RH_ACCEPT_DEVICE) {
        if (type == RH_T_TELEMETRY && rx->expect_motors != 0xFFu &&
            (rx->msg.u.telemetry.n_motors != rx->expect_motors || rx->msg.u.telemetry.n_cells != rx->expect_cells)) {
            rx->rejected[RH_REJ_LAYOUT]++;
            return RH_RX_NONE;
        }
        if (out_of_range(&rx->msg)) {
            rx->rejected[RH_REJ_RANGE]++;
            return RH_RX_NONE;
        }
    }
    if (rx->track_seq) {
        /* HELLO and INFO reset the expectation: accepted whatever their seq (3.2). */
        if (rx->has_last && type != RH_T_HELLO && type != RH_T_INFO) {
            uint16_t delta = (uint16_t)(seq - rx->last_seq);
            if (delta != 1u) {
                if (delta == 0u) {
                    rx->rejected[RH_REJ_DUPLICATE]++;
                    return RH_RX_NONE;
                }
                if (delta >= 0x8000u) {
                    if (rx->stale_run < CFG_STALE_REANCHOR) {
                        rx->stale_run++;
                        rx->rejected[RH_REJ_STALE]++;
                        return RH_RX_NONE;
                    }
                    /* 16 stale frames in a row: the peer restarted; re-anchor on this one. */
                } else {
                    rx->lost += (uint32_t)(delta - 1u);
                }
            }
        }
        rx->has_last = 1;
        rx->last_seq = seq;
        rx->stale_run = 0;
    }
    rx->accepted++;
    return RH_RX_FRAME;
}

uint8_t rh_rx_push(rh_rx_t *rx, uint8_t b) {
    if (b != 0) {
        if (rx->discarding) return RH_RX_NONE; /* rest of an oversize frame */
        if (rx->len == CFG_MAX_BODY) {
            rx->rejected[RH_REJ_OVERSIZE]++;
            rx->discarding = 1;
            rx->len = 0;
            return RH_RX_NONE;
        }
        rx->buf[rx->len++] = b;
        return RH_RX_NONE;
    }
    if (rx->discarding) { /* already counted */
        rx->discarding = 0;
        rx->len = 0;
        return RH_RX_NONE;
    }
    return frame_done(rx);
}
