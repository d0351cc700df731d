/*
 * hal.h - the one interface between the portable firmware core and a board.
 *
 * The core (core.c and friends) knows nothing about hardware: it reaches the
 * board only through the functions declared here, and the board reaches the
 * core only through the entry points of core.h.  A HAL (firmware/avr/ for the
 * ATmega2560, firmware/native/ for the Linux program coupled to the Python
 * physics) implements every hal_* function below.
 *
 * Calling model (see core.h):
 *   - The HAL calls core_init() once, then core_run(hal_time_us()) from its
 *     main loop (never from an interrupt) whenever something may be due:
 *     bytes arrived, or the time core_next_deadline_us() named has come.
 *     core_run() processes every received byte and runs every period tick
 *     that is due ("the tick": sample sensors, limits, watchdog, TELEMETRY).
 *     The core owns the schedule (absolute deadlines k * period, SPEC 5.8);
 *     the HAL's timer only has to wake the main loop in time.
 *   - All hal_* functions are called from core_run(), i.e. from the main
 *     loop; none is called from an interrupt.
 *
 * Units are in the names or documented per function.  Times are the
 * micro-second clock of hal_time_us(), unsigned 32 bit, wrapping at 2^32:
 * the core only ever compares differences ((uint32_t)(a - b)).
 */
#ifndef RHINO_FW_HAL_H
#define RHINO_FW_HAL_H

#include <stdint.h>
#include "config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ------------------------------------------------------------------------
 * Board description: what INFO reports (SPEC 4.2) and how the core runs.
 * ------------------------------------------------------------------------ */

/** One motor channel, in the motor order of every frame (SPEC 4.2). */
typedef struct {
    char name[8];                  /**< ASCII, NUL-padded (no NUL if exactly 8 chars) */
    uint32_t counts_per_rad_milli; /**< encoder counts per joint radian x 1000 */
} hal_motor_desc_t;

/** One load-cell channel (SPEC 4.2). */
typedef struct {
    char name[6];                   /**< ASCII, NUL-padded */
    uint32_t counts_per_gram_milli; /**< raw counts per gram-force x 1000 */
    uint16_t range_g;               /**< rated range (+-) of the channel, g */
} hal_cell_desc_t;

/** Everything the core needs to know about the board.  Constant after
 *  core_init(): the core reads it once there and keeps the pointer. */
typedef struct {
    uint8_t device_kind;          /**< 0 board, 1 virtual (SPEC 4.2) */
    uint8_t lockstep;             /**< 1: SPEC 5.5 lockstep (virtual devices only), else 0 */
    char serial[12];              /**< serial number, ASCII, NUL-padded */
    uint16_t voltage_limit_mv;    /**< largest output magnitude, mV; commands beyond are clamped */
    uint16_t watchdog_default_ms; /**< INFO watchdog_default_ms, ms */
    uint16_t initial_watchdog_ms; /**< watchdog in force at power-up, ms (normally = default) */
    uint16_t initial_rate_hz;     /**< rate at power-up, Hz; 0 = the highest of rates_hz (SPEC 5.2) */
    uint8_t n_rates;              /**< 1..CFG_MAX_RATES */
    uint16_t rates_hz[CFG_MAX_RATES]; /**< telemetry rates the board sustains, Hz (ascending) */
    uint8_t n_motors;             /**< 1..CFG_MAX_MOTORS */
    hal_motor_desc_t motors[CFG_MAX_MOTORS];
    uint8_t n_cells;              /**< 0..CFG_MAX_CELLS */
    hal_cell_desc_t cells[CFG_MAX_CELLS];
} hal_board_t;

/** The board description.  Called once, by core_init(). */
const hal_board_t *hal_board(void);

/* ------------------------------------------------------------------------
 * Clock
 * ------------------------------------------------------------------------ */

/** Free-running monotonic clock, microseconds, wrapping at 2^32.
 *  Real time: this is the device clock (device_time_us = now - boot time).
 *  Lockstep: it is wall time, used only for the 200 ms re-send and the 1 s
 *  streaming pause (SPEC 5.5); device time is then the core's own.
 *  Resolution: 1 us ideal; a board may step in up to 4 us (AVR: 16 MHz /64). */
uint32_t hal_time_us(void);

/* ------------------------------------------------------------------------
 * UART (or pty): raw bytes, 8N1, no flow control (SPEC 1)
 * ------------------------------------------------------------------------ */

/** Non-blocking receive: copy up to `max` bytes that have arrived into
 *  `dst` and return how many (0 if none).  Never waits. */
uint16_t hal_uart_read(uint8_t *dst, uint16_t max);

/** Free space of the transmit queue, bytes.  The core writes a frame only
 *  if it fits whole (it never sends part of a frame); a frame that does not
 *  fit is dropped and counted (core_stats_t.tx_dropped). */
uint16_t hal_uart_tx_free(void);

/** Queue `n` bytes for transmission (n <= hal_uart_tx_free(), checked by
 *  the core) and return at once; the HAL sends them in order.  The moment
 *  of this call is, for TELEMETRY, the "sending" of SPEC 4.10. */
void hal_uart_write(const uint8_t *src, uint16_t n);

/* ------------------------------------------------------------------------
 * Motor outputs
 * ------------------------------------------------------------------------ */

/** Drive the motors: mv[i] is motor i's output in millivolts, signed
 *  (positive = the direction in which its encoder counts up), for
 *  i < n_motors.  The values are final: already clamped to
 *  +-voltage_limit_mv, zeroed into active travel limits and zero in every
 *  state but ENABLED.  The HAL converts them to PWM duty and direction
 *  (duty = |mv| / supply voltage); it holds them until the next call.
 *  Called whenever the applied outputs change (at once, SPEC 5.8), after every
 *  applied SET_VOLTAGES (changed or not), and at least once per tick.  `dev_time_us` is the device time at which the change
 *  takes effect (a HAL coupled to a simulation integrates up to it with the
 *  old values first; hardware ignores it). */
void hal_motors_set(const int16_t *mv, uint32_t dev_time_us);

/* ------------------------------------------------------------------------
 * Sensors: one consistent snapshot per tick
 * ------------------------------------------------------------------------ */

/** Sensor readings of one period (SPEC 4.10). */
typedef struct {
    int32_t encoder_counts[CFG_MAX_MOTORS]; /**< quadrature counts per motor; 0 = joint angle 0 */
    int16_t cell_raw[CFG_MAX_CELLS];        /**< load-cell raw ADC counts per channel (latest sample) */
    uint16_t cell_fresh;     /**< bit i: channel i has a new sample since the previous hal_sense()
                                  (HX711 at 80 Hz is slower than the tick; the core reports the
                                  latest value either way, this is for statistics) */
    uint16_t cell_saturated; /**< bit i: channel i reads at its saturation (clip) value */
    uint16_t limits;         /**< limit switches: bit 2i motor i at its lower limit, bit 2i+1 upper */
} hal_sense_t;

/** Sample every input for the tick at device time `dev_time_us` and fill
 *  `out` (all n_motors / n_cells entries).  Called exactly once per tick,
 *  at the start of the tick, before TELEMETRY is built.  A HAL coupled to a
 *  simulation advances the physics to `dev_time_us` here (with the outputs
 *  of the last hal_motors_set()); hardware reads its counters and pins. */
void hal_sense(uint32_t dev_time_us, hal_sense_t *out);

/* ------------------------------------------------------------------------
 * Optional observation hook
 * ------------------------------------------------------------------------ */

/** Called at the end of every tick with what the board drove during it:
 *  device time (us), state (SPEC 5.1), latched fault (4.10) and the applied
 *  outputs (mV, n_motors values).  The native HAL writes --record rows here;
 *  the AVR HAL may toggle a pin for cycle measurements, or do nothing. */
void hal_tick_end(uint32_t dev_time_us, uint8_t state, uint8_t fault, const int16_t *applied_mv);

#ifdef __cplusplus
}
#endif

#endif /* RHINO_FW_HAL_H */
