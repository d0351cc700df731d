/*
 * clock.c - the device clock and the main loop's wake-up timer on Timer1.
 *
 * Timer1 runs free (normal mode) at F_CPU / 8 = 2 MHz, 0.5 us a count, and
 * overflows every 65536 counts = 32768 us = 2^15 us exactly, so
 * hal_time_us() = overflows * 2^15 + TCNT1 / 2 wraps at 2^32 us as hal.h asks.
 * Compare-A wakes the sleeping main loop at the core's next deadline
 * (core_next_deadline_us()); the overflow interrupt wakes it at least every
 * 32.8 ms.  The core owns the schedule (absolute deadlines, SPEC 5.8): this
 * file only has to wake it in time.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "avr_hal.h"
#include "hal.h"
#include "pins.h"

#if F_CPU != 16000000UL
#error "clock.c assumes 16 MHz (2 counts per microsecond at /8)"
#endif

static volatile uint32_t t1_overflows;
/* Set by compare A (the armed deadline), the overflow and the UART's RX interrupt: the
 * main loop then looks at the ring and the clock; other wake-ups (the UART's data-register-
 * empty, encoders, ADC) go straight back to sleep. */
volatile uint8_t main_wake __attribute__((used));

ISR(TIMER1_OVF_vect)
{
    t1_overflows++;
    main_wake = 1;
}

/* main_wake = 1 in 4 instructions (ldi and sts leave SREG alone). */
ISR(TIMER1_COMPA_vect, ISR_NAKED)
{
    __asm__ __volatile__("push r24\n\t"
                         "ldi  r24, 1\n\t"
                         "sts  main_wake, r24\n\t"
                         "pop  r24\n\t"
                         "reti\n\t");
}

void clock_init(void)
{
    TCCR1A = 0;
    TCCR1B = _BV(CS11); /* clk/8, normal mode */
    TCNT1 = 0;
    TIFR1 = _BV(TOV1) | _BV(OCF1A);
    TIMSK1 = _BV(TOIE1);
}

uint32_t clock_now_us_locked(void)
{
    uint16_t t = TCNT1;
    uint32_t ovf = t1_overflows;
    /* An overflow that happened since interrupts were disabled: count it if TCNT1 was read after it. */
    if ((TIFR1 & _BV(TOV1)) && t < 0x8000u)
        ovf++;
    return (ovf << 15) + (uint32_t)(t >> 1);
}

uint32_t hal_time_us(void)
{
    uint32_t now;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { now = clock_now_us_locked(); }
    return now;
}

void clock_arm_wake_locked(uint32_t delta_us)
{
    if (delta_us == 0u || delta_us >= 32768u) {
        TIMSK1 &= (uint8_t)~_BV(OCIE1A);
        return;
    }
    OCR1A = (uint16_t)(TCNT1 + (uint16_t)(delta_us << 1));
    TIFR1 = _BV(OCF1A);
    TIMSK1 |= _BV(OCIE1A);
}
