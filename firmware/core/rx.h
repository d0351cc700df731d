/*
 * rx.h - the streaming receiver of protocol/SPEC.md (2.4, 2.5, 3.2, 6.1, 6.6).
 *
 * Bytes go in one at a time; it never fails on garbage: every rejected frame
 * is counted under exactly one reason (6.6).  It never buffers more than one
 * COBS body (255 bytes).  The checks run in the order of 6.5: framing, version,
 * type, length, sequence.  CRC-valid frames refused for version, type or length
 * are reported so that a device can NAK them.
 */
#ifndef RHINO_FW_RX_H
#define RHINO_FW_RX_H

#include <stdint.h>
#include "codec.h"
#include "config.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Reject reasons (SPEC 6.6), in the order the checks are made. */
enum {
    RH_REJ_EMPTY = 0,
    RH_REJ_OVERSIZE,
    RH_REJ_COBS,
    RH_REJ_SHORT,
    RH_REJ_CRC,
    RH_REJ_VERSION,
    RH_REJ_UNKNOWN,
    RH_REJ_DIRECTION,
    RH_REJ_LENGTH,
    RH_REJ_DUPLICATE,
    RH_REJ_STALE,
    RH_REJ_RANGE,   /* host only (SPEC 1.1, 6.7): INFO or TELEMETRY value out of its range */
    RH_REJ_LAYOUT,  /* host only (SPEC 1.1, 6.7): TELEMETRY counts other than rh_rx_expect_counts() */
    RH_REJ_COUNT
};

/** Which types a receiver accepts. */
enum { RH_ACCEPT_DEVICE = 0, RH_ACCEPT_HOST = 1, RH_ACCEPT_ANY = 2 };

/** What one byte completed. */
enum {
    RH_RX_NONE = 0,     /* nothing completed, or a frame silently dropped (and counted) */
    RH_RX_FRAME = 1,    /* a frame passed every check: rx->type, rx->seq, rx->msg */
    RH_RX_REJECTED = 2  /* a CRC-valid frame refused: rx->reason, rx->type, rx->seq (NAK it) */
};

typedef struct {
    uint8_t accept;       /* RH_ACCEPT_* */
    uint8_t track_seq;    /* apply SPEC 3.2 */
    uint8_t discarding;   /* inside an oversize frame */
    uint8_t has_last;     /* a frame has anchored the sequence */
    uint16_t len;         /* bytes in buf */
    uint16_t last_seq;    /* seq of the last accepted frame */
    uint8_t stale_run;    /* consecutive stale frames */
    uint8_t reason;       /* of the latest RH_RX_REJECTED */
    uint8_t type;         /* header type of the latest completed frame */
    uint8_t expect_motors, expect_cells; /* host: TELEMETRY counts INFO announced (0xFF: any) */
    uint16_t seq;         /* header seq of the latest completed frame */
    uint32_t rejected[RH_REJ_COUNT]; /* counts by reason (wrap) */
    uint32_t accepted;    /* frames accepted */
    uint32_t valid;       /* "valid frames" (SPEC 1.1, 5.2): framing and CRC right, header version 1,
                             whatever happens next (NAK, sequence drop, refusal) */
    uint32_t lost;        /* frames inferred lost from seq gaps */
    uint8_t buf[CFG_MAX_BODY]; /* the COBS body, then (decoded in place) the unstuffed frame */
    rh_msg_t msg;         /* the latest accepted message */
} rh_rx_t;

/** Reset a receiver (counters included). */
void rh_rx_init(rh_rx_t *rx, uint8_t accept, uint8_t track_seq);

/** Host side: drop (reason `layout`) every TELEMETRY whose counts differ from these (SPEC 6.7). */
void rh_rx_expect_counts(rh_rx_t *rx, uint8_t n_motors, uint8_t n_cells);

/** Forget the expected sequence number (the next frame re-anchors it). */
void rh_rx_reset_sequence(rh_rx_t *rx);

/** Feed one byte; returns RH_RX_NONE, RH_RX_FRAME or RH_RX_REJECTED. */
uint8_t rh_rx_push(rh_rx_t *rx, uint8_t b);

/** Sum of rejected[] (mod 2^32). */
uint32_t rh_rx_rejected_total(const rh_rx_t *rx);

#ifdef __cplusplus
}
#endif

#endif /* RHINO_FW_RX_H */
