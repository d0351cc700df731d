/*
 * io.c - motor outputs, quadrature encoders, limit switches, load cells (ADC) and the
 * tick diagnostics of the ATmega2560 HAL.  Pins: pins.h.
 *
 * Motors: LMD18200-class H-bridges, one PWM and one DIR input each (BRAKE held low).
 *   Timer3 and Timer4 in phase-correct PWM with TOP = ICRn = 400: 20 kHz, 400 steps
 *   (30 mV at 12 V).  duty = |mv| / SUPPLY_MV, DIR = sign.
 * Encoders: both edges of A and B interrupt (PCINT0 on port B, INT0..3 on port D); the
 *   quadrature state table (previous AB, current AB) gives -1, 0, +1 (folded into bit tests,
 *   see QSTEP); a change of both lines between two interrupts is an invalid transition,
 *   counted per motor and not counted as motion.
 *   The ISRs add into 16-bit accumulators; hal_sense() drains them into the 32-bit
 *   counts the protocol reports, so the ISRs stay short (the port B handler serves four encoders).
 * Limits: read once per tick, active low with pull-ups by default (pins.h).
 * Load cells: the ADC converts A0..A5 round-robin in a chain of interrupts (624 us for
 *   all six at the 125 kHz ADC clock); hal_sense() copies the latest value of each, so
 *   every reading is at most 624 us old whatever the telemetry rate.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "avr_hal.h"
#include "core.h"
#include "hal.h"
#include "pins.h"

/* ---- encoders ------------------------------------------------------------ */
/* Each encoder is a pair of bits AB = (B << 1) | A; counting up, A leads B:
 * 00 -> 01 -> 11 -> 10 -> 00.  When exactly one line of a pair changed, the step is -1
 * if (previous A) xor (current B) is 1, else +1 (check the eight valid transitions);
 * both lines changed at once is an invalid transition (an edge was missed), counted
 * and not counted as motion.  This is the 16-entry state table, folded into two bit
 * tests per pair: no table lookup, no pointer registers, a short ISR prologue. */
static volatile int16_t enc_acc[N_MOTORS];
static volatile uint8_t enc_err[N_MOTORS];
static uint8_t enc_prev_b;
static uint8_t enc_prev_d;
static int32_t enc_count[N_MOTORS];

/* `changed` = prev ^ now, `dir` = prev ^ (now >> 1); pair at bit `shift` is encoder i. */
#define QSTEP(i, changed, dir, shift)                                                   \
    do {                                                                                \
        if ((changed) & (3u << (shift))) {                                              \
            if (((changed) & (3u << (shift))) == (3u << (shift)))                       \
                enc_err[i]++;                                                           \
            else if ((dir) & (1u << (shift)))                                           \
                enc_acc[i]--;                                                           \
            else                                                                        \
                enc_acc[i]++;                                                           \
        }                                                                               \
    } while (0)

ISR(ENC_B_VECT)
{
    uint8_t now = ENC_B_PIN;
    uint8_t prev = enc_prev_b;
    enc_prev_b = now;
    uint8_t changed = (uint8_t)(prev ^ now);
    uint8_t dir = (uint8_t)(prev ^ (uint8_t)(now >> 1));
    QSTEP(0, changed, dir, 0);
    QSTEP(1, changed, dir, 2);
    QSTEP(2, changed, dir, 4);
    QSTEP(3, changed, dir, 6);
}

/* INT0..INT3 = PD0..PD3 = motor 4's A/B, motor 5's A/B: one handler for all four. */
ISR(INT0_vect)
{
    uint8_t now = (uint8_t)(ENC_D_PIN & ENC_D_MASK);
    uint8_t prev = enc_prev_d;
    enc_prev_d = now;
    uint8_t changed = (uint8_t)(prev ^ now);
    uint8_t dir = (uint8_t)(prev ^ (uint8_t)(now >> 1));
    QSTEP(4, changed, dir, 0);
    QSTEP(5, changed, dir, 2);
}
ISR(INT1_vect, ISR_ALIASOF(INT0_vect));
ISR(INT2_vect, ISR_ALIASOF(INT0_vect));
ISR(INT3_vect, ISR_ALIASOF(INT0_vect));

uint8_t io_encoder_errors(uint8_t motor)
{
    return motor < N_MOTORS ? enc_err[motor] : 0u;
}

/* ---- load cells ------------------------------------------------------------ */
/* The ADC converts A0..A5 round-robin without pause (one conversion per 104 us at the
 * 125 kHz ADC clock, all six in 624 us): each interrupt stores a channel's result, marks it
 * new and starts the next channel.  hal_sense() copies the latest six, so a reading is at
 * most 624 us old at any telemetry rate (about 2 % of the CPU for 9,600 interrupts/s). */
static volatile uint16_t adc_val[N_CELLS];
static volatile uint8_t adc_new;     /* bit i: channel i converted since the last hal_sense() */
static uint8_t adc_ch;               /* channel being converted (ISR only, after init) */

ISR(ADC_vect)
{
    uint8_t ch = adc_ch;
    adc_val[ch] = ADC;
    adc_new |= (uint8_t)(1u << ch);
    if (++ch >= N_CELLS)
        ch = 0;
    adc_ch = ch;
    ADMUX = (uint8_t)(ADC_REF_BITS | (CELL_ADC_FIRST + ch));
    ADCSRA |= _BV(ADSC);
}

/* ---- motors ------------------------------------------------------------------ */
static volatile uint16_t *const pwm_ocr[N_MOTORS] = PWM_OCR_LIST;
/* TOP / SUPPLY_MV in 16.16 fixed point: 400 / 12000 -> 2185 (duty error < 0.1 count). */
#define DUTY_SCALE_Q16 ((uint32_t)(((uint64_t)PWM_TOP << 16) + SUPPLY_MV / 2u) / SUPPLY_MV)

void hal_motors_set(const int16_t *mv, uint32_t dev_time_us)
{
    (void)dev_time_us; /* hardware applies at once */
    uint8_t dir = 0;
    for (uint8_t i = 0; i < N_MOTORS; i++) {
        int16_t v = mv[i];
        uint16_t mag;
        if (v < 0) {
            mag = (uint16_t)(-(int32_t)v);
        } else {
            mag = (uint16_t)v;
            dir |= (uint8_t)(1u << i);
        }
        if (mag > SUPPLY_MV)
            mag = SUPPLY_MV;
        /* duty counts = |mv| * TOP / SUPPLY_MV, as a multiply and a shift (no division on the AVR) */
        uint16_t duty = (uint16_t)(((uint32_t)mag * DUTY_SCALE_Q16 + 0x8000u) >> 16);
        if (duty > PWM_TOP)
            duty = PWM_TOP;
        *pwm_ocr[i] = duty;
    }
    dir ^= (uint8_t)MOTOR_INVERT_MASK;
    DIR_PORT = (uint8_t)((DIR_PORT & (uint8_t)~DIR_MASK) | (dir & DIR_MASK));
}

/* ---- sensing ------------------------------------------------------------------ */
void hal_sense(uint32_t dev_time_us, hal_sense_t *out)
{
    (void)dev_time_us;
    TICK_MARK_REG = TICK_MARK_START;
    TICK_PORT |= _BV(TICK_BIT);

    int16_t acc[N_MOTORS];
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        for (uint8_t i = 0; i < N_MOTORS; i++) {
            acc[i] = enc_acc[i];
            enc_acc[i] = 0;
        }
    }
    for (uint8_t i = 0; i < N_MOTORS; i++) {
        enc_count[i] += (ENC_INVERT_MASK & (1u << i)) ? -(int32_t)acc[i] : (int32_t)acc[i];
        out->encoder_counts[i] = enc_count[i];
    }

    uint16_t raw_adc[N_CELLS];
    uint8_t fresh;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        for (uint8_t i = 0; i < N_CELLS; i++)
            raw_adc[i] = adc_val[i];
        fresh = adc_new;
        adc_new = 0;
    }
    uint16_t sat = 0;
    for (uint8_t i = 0; i < N_CELLS; i++) {
        int16_t raw = (int16_t)((int16_t)raw_adc[i] - CELL_ZERO_COUNTS);
        out->cell_raw[i] = raw;
        if (raw <= -CELL_ZERO_COUNTS || raw >= (int16_t)(CELL_ADC_MAX - CELL_ZERO_COUNTS))
            sat |= (uint16_t)(1u << i);
    }
    out->cell_fresh = fresh;
    out->cell_saturated = sat;

    uint16_t lim = (uint16_t)LIM_LO_PIN | (uint16_t)((uint16_t)(LIM_HI_PIN & LIM_HI_MASK) << 8);
#if LIMIT_ACTIVE_LOW
    lim = (uint16_t)(~lim & (0xFFu | ((uint16_t)LIM_HI_MASK << 8)));
#endif
    out->limits = lim;
}

void hal_tick_end(uint32_t dev_time_us, uint8_t state, uint8_t fault, const int16_t *applied_mv)
{
    (void)dev_time_us;
    (void)fault;
    (void)applied_mv;
    if (state == CORE_ENABLED)
        ENABLED_PORT |= _BV(ENABLED_BIT);
    else
        ENABLED_PORT &= (uint8_t)~_BV(ENABLED_BIT);
    TICK_PORT &= (uint8_t)~_BV(TICK_BIT);
    TICK_MARK_REG = TICK_MARK_END;
}

/* ---- init ---------------------------------------------------------------------- */
void io_init(void)
{
    /* Outputs low before they become outputs: motors off, brake off. */
    DIR_PORT &= (uint8_t)~DIR_MASK;
    DIR_DDR |= DIR_MASK;
    BRAKE_PORT &= (uint8_t)~_BV(BRAKE_BIT);
    BRAKE_DDR |= _BV(BRAKE_BIT);
    TICK_DDR |= _BV(TICK_BIT);
    ENABLED_DDR |= _BV(ENABLED_BIT);

    /* PWM: mode 10 (phase correct, TOP = ICRn), non-inverting on A, B, C, clk/1. */
    OCR3A = 0; OCR3B = 0; OCR3C = 0;
    OCR4A = 0; OCR4B = 0; OCR4C = 0;
    ICR3 = PWM_TOP;
    ICR4 = PWM_TOP;
    TCCR3A = _BV(COM3A1) | _BV(COM3B1) | _BV(COM3C1) | _BV(WGM31);
    TCCR3B = _BV(WGM33) | _BV(CS30);
    TCCR4A = _BV(COM4A1) | _BV(COM4B1) | _BV(COM4C1) | _BV(WGM41);
    TCCR4B = _BV(WGM43) | _BV(CS40);
    DDRE |= PWM_DDR_E_MASK;
    DDRH |= PWM_DDR_H_MASK;

    /* Encoders: inputs, pull-ups, an interrupt on every edge of every line. */
    ENC_B_DDR = 0x00;
    ENC_D_DDR &= (uint8_t)~ENC_D_MASK;
#if ENC_PULLUPS
    ENC_B_PORT = 0xFF;
    ENC_D_PORT |= ENC_D_MASK;
#endif
    enc_prev_b = ENC_B_PIN;
    enc_prev_d = (uint8_t)(ENC_D_PIN & ENC_D_MASK);
    ENC_B_PCMSK = 0xFF;
    PCIFR = _BV(ENC_B_PCIE);
    PCICR |= _BV(ENC_B_PCIE);
    EICRA = ENC_D_EICRA;
    EIFR = ENC_D_EIMSK;
    EIMSK = ENC_D_EIMSK;

    /* Limits: inputs with pull-ups. */
    LIM_LO_DDR = 0x00;
    LIM_LO_PORT = 0xFF;
    LIM_HI_DDR &= (uint8_t)~LIM_HI_MASK;
    LIM_HI_PORT |= LIM_HI_MASK;

    /* Load cells: digital input buffers off on A0..A5, ADC on, the first conversion; the
     * interrupt chain then runs for ever.  Until every channel has been converted once the
     * readings are the mid-scale zero. */
    for (uint8_t i = 0; i < N_CELLS; i++)
        adc_val[i] = CELL_ZERO_COUNTS;
    DIDR0 = (uint8_t)(((1u << N_CELLS) - 1u) << CELL_ADC_FIRST);
    ADCSRB = 0;
    adc_ch = 0;
    ADMUX = (uint8_t)(ADC_REF_BITS | CELL_ADC_FIRST);
    ADCSRA = (uint8_t)(_BV(ADEN) | _BV(ADIE) | _BV(ADSC) | _BV(ADIF) | ADC_PRESCALER_BITS);
}
