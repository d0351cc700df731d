/* rx.c - streaming receiver (SPEC 2.5 pseudo-code, 3.2 sequence rule, 6.6 reasons). */
#include "rx.h"

#include <string.h>

void rh_rx_init(rh_rx_t *rx, uint8_t accept, uint8_t track_seq) {
    memset(rx, 0, sizeof *rx);
    rx->accept = accept;
    rx->track_seq = track_seq;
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
    uint8_t type, st;
    uint16_t seq;
    if (rx->len == 0) {
        rx->rejected[RH_REJ_EMPTY]++;
        return RH_RX_NONE;
    }
    n = rh_cobs_decode(rx->buf, rx->len, rx->buf); /* in place */
    rx->len = 0;
    if (n < 0) {
        rx->rejected[RH_REJ_COBS]++;
        return RH_RX_NONE;
    }
    if (n < (int16_t)CFG_MIN_RAW) {
        rx->rejected[RH_REJ_SHORT]++;
        return RH_RX_NONE;
    }
    if (rh_crc16(rx->buf, (uint16_t)(n - 2)) != rh_get16(rx->buf + n - 2)) {
        rx->rejected[RH_REJ_CRC]++;
        return RH_RX_NONE;
    }
    type = rx->buf[1];
    seq = rh_get16(rx->buf + 2);
    rx->type = type;
    rx->seq = seq;
    if (rx->buf[0] != CFG_PROTO_MAJOR) return reject(rx, RH_REJ_VERSION);
    if (!accepts(rx, type)) return reject(rx, rh_type_known(type) ? RH_REJ_DIRECTION : RH_REJ_UNKNOWN);
    st = rh_payload_unpack(type, rx->buf + CFG_HEADER_BYTES, (uint16_t)(n - (int16_t)(CFG_HEADER_BYTES + CFG_CRC_BYTES)),
                           &rx->msg);
    if (st != RH_UNPACK_OK) return reject(rx, RH_REJ_LENGTH);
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
