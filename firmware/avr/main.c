/*
 * main.c - the ATmega2560 board: start-up, the main loop of core.h, sleep between events.
 *
 * The main loop is the one of firmware/core/core.h: core_run(hal_time_us()), then sleep
 * (SLEEP_MODE_IDLE: timers, USART and ADC keep running) until a byte arrives (USART RX
 * interrupt), the core's next deadline comes (Timer1 compare A) or Timer1 overflows
 * (every 32.8 ms).  Interrupts are disabled between the last check and the SLEEP
 * instruction (sei; sleep executes the sleep before any interrupt), so no wake-up is lost.
 * sei and sleep back to back: the CPU then executes the SLEEP before taking an interrupt.
 * The AVR's hardware watchdog (250 ms) resets the board if the main loop ever hangs; a
 * reset leaves every pin an input, so the H-bridges' PWM inputs fall low (pull-downs on
 * the shield) and the motors stop.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>

#include "avr_hal.h"
#include "core.h"
#include "hal.h"
#include "pins.h"

/* simavr reads the part and clock from this section of the .elf; it is not in .text or
 * .data, so the .hex that avrdude flashes is the same with or without it. */
#if defined(__has_include)
#if __has_include(<avr/avr_mcu_section.h>)
#include <avr/avr_mcu_section.h>
AVR_MCU(F_CPU, "atmega2560");
AVR_MCU_VOLTAGES(5000, 5000, 5000);
#endif
#endif

/* Below this the main loop does not sleep: the deadline is as good as due. */
#define WAKE_MARGIN_US 4u

/* The watchdog survives a reset on the ATmega2560: turn it off before anything else. */
void wdt_off_early(void) __attribute__((naked, used, section(".init3")));
void wdt_off_early(void)
{
    MCUSR = 0;
    wdt_disable();
}

int main(void)
{
    io_init();
    board_init();
    clock_init();
    uart_init();
    set_sleep_mode(SLEEP_MODE_IDLE);
    sleep_enable();
    sei();
    core_init();
    wdt_enable(WDTO_250MS);

    for (;;) {
        wdt_reset();
        core_run(hal_time_us());
        uint8_t none = 0;
        uint32_t deadline = core_next_deadline_us(&none);
        uint32_t armed = 0;
        uint8_t check = 1;
        /* Sleep until the core has work: bytes, or its deadline.  Every interrupt ends a
         * SLEEP; only those that set main_wake (a received byte, compare A, the overflow)
         * make the loop look at the ring and the clock, the others (the UART's data-register-
         * empty 82 times per TELEMETRY, encoders, ADC) cost 6 cycles here.  SE stays set:
         * this is the only SLEEP instruction. */
        for (;;) {
            cli();
            if (check || main_wake) {
                main_wake = 0;
                check = 0;
                wdt_reset(); /* the overflow wakes this loop at least every 32.8 ms */
                if (uart_rx_pending())
                    break;
                if (!none) {
                    uint32_t delta = deadline - clock_now_us_locked();
                    if ((int32_t)delta <= (int32_t)WAKE_MARGIN_US)
                        break;
                    if (armed != deadline) { /* OCR1A is absolute: arm once per deadline */
                        clock_arm_wake_locked(delta);
                        armed = delta < 32768u ? deadline : 0u;
                    }
                } else if (armed == 0u) {
                    clock_arm_wake_locked(0);
                    armed = 1u;
                }
            }
            sei();
            sleep_cpu();
        }
        sei();
    }
}
