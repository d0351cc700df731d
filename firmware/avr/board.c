/*
 * board.c - what INFO reports about this board (hal_board(), SPEC 4.2).
 *
 * Sources of the numbers:
 *   counts_per_rad: the XR-1 demo software (field notes: qbarnes/rhino_robots_xr-1,
 *     demo-bas.txt): elbow and shoulder 500.4, waist 416.67, wrist 724.6 counts/rad,
 *     wrist rotate 4 counts/deg = 229.183 counts/rad; the gripper is assumed equal to
 *     the elbow (500.4), as virtual_rhino/physics/constants.py assumes.
 *   load cells: ADC counts after the bridge amplifier (io.c); the amplifier gain is
 *     chosen so that a channel's rated range spans +-500 of the ADC's +-512 counts:
 *     z and x 500 g at 1 count/g (1000 milli), y 2000 g at 0.25 count/g (250 milli).
 *     A different amplifier changes these two numbers, nothing else.
 *   rates: those the CPU sustains, measured in the emulator (firmware/README.md, budgets):
 *     one TELEMETRY cycle (TELEMETRY out, SET_VOLTAGES in, the tick, the UART interrupts)
 *     costs about 25,000-31,000 cycles = 1.6-1.9 ms of the 16 MHz CPU with this core, so
 *     250 Hz leaves about half the CPU free, 500 Hz (~88 % busy) none, 1 kHz is
 *     impossible.  TOP_RATE_HZ=500 (make -C firmware/avr TOP_RATE_HZ=500) offers 500 Hz
 *     anyway; 1000 also needs BAUD=2000000 (SPEC 1.2) and a faster core.
 *   voltage limit 12 V: the XR-1 motors' supply (SUPPLY_MV); watchdog 50 ms as the
 *     virtual device.
 *   serial: EEPROM bytes 0..11 if programmed (first byte not 0xFF), else "MEGA2560".
 */
#include <avr/eeprom.h>
#include <string.h>

#include "avr_hal.h"
#include "hal.h"
#include "pins.h"

#ifndef TOP_RATE_HZ
#define TOP_RATE_HZ 250
#endif
#if TOP_RATE_HZ >= 1000 && BAUD < 2000000UL
#error "1 kHz in-period needs 2 Mbaud (SPEC 1.2): build with BAUD=2000000"
#endif

static hal_board_t board = {
    .device_kind = 0,
    .lockstep = 0,
    .serial = "MEGA2560",
    .voltage_limit_mv = SUPPLY_MV,
    .watchdog_default_ms = 50,
    .initial_watchdog_ms = 50,
    .initial_rate_hz = 0, /* the highest of rates_hz (SPEC 5.2) */
#if TOP_RATE_HZ >= 1000
    .n_rates = 5,
    .rates_hz = {100, 200, 250, 500, 1000},
#elif TOP_RATE_HZ >= 500
    .n_rates = 4,
    .rates_hz = {100, 200, 250, 500},
#else
    .n_rates = 3,
    .rates_hz = {100, 200, 250},
#endif
    .n_motors = N_MOTORS,
    .motors = {
        {"elbow", 500400ul},
        {"shoulder", 500400ul},
        {"waist", 416670ul},
        {"wrist", 724600ul},
        {"wristrot", 229183ul},
        {"gripper", 500400ul},
    },
    .n_cells = N_CELLS,
    .cells = {
        {"Lz", 1000ul, 500u},
        {"Lx", 1000ul, 500u},
        {"Ly", 250ul, 2000u},
        {"Rz", 1000ul, 500u},
        {"Rx", 1000ul, 500u},
        {"Ry", 250ul, 2000u},
    },
};

void board_init(void)
{
    uint8_t ee[sizeof board.serial];
    eeprom_read_block(ee, (const void *)0, sizeof ee);
    if (ee[0] != 0xFFu && ee[0] != 0u) {
        for (uint8_t i = 0; i < sizeof ee; i++)
            board.serial[i] = (ee[i] >= 0x20u && ee[i] < 0x7Fu) ? (char)ee[i] : '\0';
    }
}

const hal_board_t *hal_board(void) { return &board; }
