/*
 * core.h - entry points of the portable firmware core, called by a HAL.
 *
 * The core implements the device side of protocol/SPEC.md: framing (COBS,
 * CRC-16), the message codec, the streaming decoder, the header sequence
 * rule, the state machine, the watchdog, the latching stop, clamping, NAKs,
 * the telemetry scheduler (real time and lockstep) and statistics.  It has no
 * heap and no hardware access: all of that is in hal.h.
 *
 * A HAL's main loop, in full:
 *
 *     core_init();
 *     for (;;) {
 *         core_run(hal_time_us());
 *         sleep until bytes arrive or hal_time_us() reaches core_next_deadline_us()
 *     }
 */
#ifndef RHINO_FW_CORE_H
#define RHINO_FW_CORE_H

#include <stdint.h>
#include "config.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Device states (SPEC 5.1). */
enum {
    CORE_POWER_UP = 0,
    CORE_DISABLED = 1,
    CORE_ENABLED = 2,
    CORE_STOPPED = 3,
    CORE_FAULTED = 4
};

/** Reject reasons of the receiver (SPEC 6.6), indices of core_stats_t.rejects. */
enum {
    CORE_REJ_EMPTY = 0,
    CORE_REJ_OVERSIZE,
    CORE_REJ_COBS,
    CORE_REJ_SHORT,
    CORE_REJ_CRC,
    CORE_REJ_VERSION,
    CORE_REJ_UNKNOWN,
    CORE_REJ_DIRECTION,
    CORE_REJ_LENGTH,
    CORE_REJ_DUPLICATE,
    CORE_REJ_STALE,
    CORE_REJ_RANGE,   /* host side only */
    CORE_REJ_LAYOUT,  /* host side only */
    CORE_REJ_COUNT
};

/** The device's own refusals of decoded frames (SPEC 1.1, 6.6), indices of core_stats_t.refusals. */
enum {
    CORE_REF_VERSION = 0,  /* HELLO of another major */
    CORE_REF_LENGTH,       /* SET_VOLTAGES count other than n_motors */
    CORE_REF_BAD_STATE,
    CORE_REF_BAD_VALUE,
    CORE_REF_STALE_COMMAND,
    CORE_REF_THROTTLED,    /* BAD_STATE refusals beyond the one NAK per period */
    CORE_REF_COUNT
};

/** Statistics (all counters wrap). */
typedef struct {
    uint32_t rejects[CORE_REJ_COUNT]; /**< frames dropped or NAKed by the receiver, by reason (6.6) */
    uint32_t naks_sent;        /**< NAK frames sent, every code */
    uint32_t refused;          /**< frames refused by the core after the receiver (the sum of refusals[]) */
    uint32_t refusals[CORE_REF_COUNT]; /**< the same by reason */
    uint32_t frames_accepted;  /**< frames that passed every receiver check */
    uint32_t lost;             /**< host frames counted lost from seq gaps (3.2) */
    uint32_t telemetry_sent;   /**< TELEMETRY frames handed to the UART (incl. lockstep re-sends) */
    uint32_t tx_dropped;       /**< frames dropped because the transmit queue was full */
    uint32_t ticks;            /**< period ticks run */
    uint32_t late_cycles;      /**< TELEMETRY sent with CMD_LATE */
    uint32_t bytes_in;         /**< bytes received */
    uint32_t bytes_out;        /**< bytes queued for transmission */
} core_stats_t;

/** Reset the core to power-up (state POWER_UP) and read hal_board().  Safe to call again. */
void core_init(void);

/** Process all received bytes and every period tick due by `now_us`
 *  (hal_time_us()).  The first call boots (POWER_UP -> DISABLED, EVENT BOOT). */
void core_run(uint32_t now_us);

/** Clock time (hal_time_us() scale) at which core_run() has work to do next
 *  without new bytes.  Sets *none to 1 when there is nothing to do until bytes
 *  arrive (lockstep, silent); otherwise 0. */
uint32_t core_next_deadline_us(uint8_t *none);

/** Current state (CORE_*). */
uint8_t core_state(void);

/** Latched fault: 0 none, 1 WATCHDOG, 2 STALL, 3 INTERNAL (SPEC 4.10). */
uint8_t core_fault(void);

/** telemetry_seq of the latest TELEMETRY (0 before the first). */
uint32_t core_telemetry_seq(void);

/** Telemetry period now in force, us (1e6 / rate). */
uint32_t core_period_us(void);

/** Device time of the next period tick, us (lockstep: if the latest TELEMETRY is answered). */
uint32_t core_next_tick_us(void);

/** Device time of the latest tick, us. */
uint32_t core_device_time_us(void);

/** rx_errors as TELEMETRY reports it (every rejected frame, mod 2^16). */
uint16_t core_rx_errors(void);

/** The stale rule of SPEC 1.1 (4.6): may a SET_VOLTAGES answering `telemetry_seq` be applied, given
 *  the first TELEMETRY sent after the ENABLE (`anchor`), the latest sent (`last`) and the command
 *  applied since the ENABLE (`applied_seq`, 0 if none)?  u32 serial-number arithmetic. */
uint8_t core_command_is_current(uint32_t telemetry_seq, uint32_t anchor, uint32_t last, uint32_t applied_seq);

/** Statistics. */
const core_stats_t *core_stats(void);

#ifdef __cplusplus
}
#endif

#endif /* RHINO_FW_CORE_H */
