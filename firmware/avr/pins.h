/*
 * pins.h - the one pin map of the rhino-hil board firmware on an Arduino Mega 2560
 * (ATmega2560 at 16 MHz).  Every pin, port, timer and ADC channel the AVR HAL
 * touches is named here and nowhere else; firmware/README.md prints the same
 * table for wiring, and firmware/sim/ (the simavr harness) drives the same pins.
 *
 * Motor order is the protocol's (SPEC 4.2, DESIGN 1):
 *   0 elbow, 1 shoulder, 2 waist, 3 wrist, 4 wristrot, 5 gripper.
 *
 * Summary (Arduino pin names in brackets):
 *   USART0            PE0 RXD0 [D0], PE1 TXD0 [D1]: the board's USB bridge (ATmega16U2)
 *   PWM, 20 kHz       motor 0..2: OC3A PE3 [D5], OC3B PE4 [D2], OC3C PE5 [D3]
 *                     motor 3..5: OC4A PH3 [D6], OC4B PH4 [D7], OC4C PH5 [D8]
 *   direction         motor 0..5: PA0..PA5 [D22..D27]   (LMD18200 DIR input)
 *   brake             PA6 [D28], held low: LMD18200 BRAKE inputs (coast off, PWM drives)
 *   encoders A/B      motor 0..3: PB0..PB7 [D53 D52 D51 D50 D10 D11 D12 D13] (PCINT0..7)
 *                     motor 4..5: PD0..PD3 [D21 D20 D19 D18] (INT0..INT3, any edge)
 *                     A on the even bit, B on the odd bit of each pair
 *   limit switches    motor 0..3: PC0..PC7 [D37..D30], motor 4..5: PL0..PL3 [D49..D46]
 *                     bit 2i lower, bit 2i+1 upper: the TELEMETRY `limits` layout (SPEC 4.10)
 *   load cells        ADC0..ADC5 [A0..A5], one bridge amplifier per channel, 0..5 V, AVCC reference
 *   tick marker       PG2 [D39]: high from the start to the end of each period tick (scope it)
 *   enabled           PG0 [D41]: high while ENABLED (an LED, or a relay on the motor supply)
 *
 * Why these encoder pins: every one of the 12 lines needs an interrupt on both edges.
 * PCINT0 (port B) and INT0..3 are the interrupt pins of the Mega that are broken out,
 * not taken by USART0 or the PWM timers, and modelled by simavr 1.6 (which models no
 * pin-change interrupt on ports J and K).  PB7 also drives the on-board "L" LED through
 * its buffer: it flickers with encoder 3's B line.
 */
#ifndef RHINO_AVR_PINS_H
#define RHINO_AVR_PINS_H

#include <avr/io.h>

/* ---- clock and link ------------------------------------------------------ */
#ifndef F_CPU
#define F_CPU 16000000UL            /* Arduino Mega 2560 crystal */
#endif
#ifndef BAUD
#define BAUD 1000000UL              /* SPEC 1: >= 1 Mbaud, the host's default; carries 500 Hz in-period (SPEC 1.2) */
#endif
/* U2X = 1: UBRR = F_CPU / (8 BAUD) - 1, exact at 1 Mbaud (1) and 2 Mbaud (0). */
#define UART_UBRR ((uint16_t)(F_CPU / (8UL * BAUD) - 1UL))
#if (F_CPU % (8UL * BAUD)) != 0
#error "BAUD is not exact at this F_CPU with U2X (use 1000000 or 2000000 at 16 MHz)"
#endif

/* ---- motors: PWM on Timer3 and Timer4, phase correct, TOP = ICRn --------- */
#define N_MOTORS 6u
#define PWM_TOP 400u                 /* 16 MHz / (2 * 400) = 20 kHz: above hearing, LMD18200 <= 500 kHz */
#define SUPPLY_MV 12000u             /* motor supply (XR-1 motors are 12 V): duty = |mv| / SUPPLY_MV */
/* Output-compare registers, motor order. */
#define PWM_OCR_LIST { &OCR3A, &OCR3B, &OCR3C, &OCR4A, &OCR4B, &OCR4C }
/* PWM pins as outputs: PE3, PE4, PE5 and PH3, PH4, PH5. */
#define PWM_DDR_E_MASK (_BV(PE3) | _BV(PE4) | _BV(PE5))
#define PWM_DDR_H_MASK (_BV(PH3) | _BV(PH4) | _BV(PH5))
/* Direction: PA0..PA5, bit i = motor i; 1 = positive voltage (encoder counts up). */
#define DIR_PORT PORTA
#define DIR_DDR DDRA
#define DIR_MASK 0x3Fu
/* LMD18200 BRAKE inputs, all tied to one pin held low (no braking). */
#define BRAKE_PORT PORTA
#define BRAKE_DDR DDRA
#define BRAKE_BIT PA6
/* Per-motor wiring fixes: bit i set flips motor i's direction output
 * (swap here instead of swapping the motor leads). */
#ifndef MOTOR_INVERT_MASK
#define MOTOR_INVERT_MASK 0x00u
#endif

/* ---- quadrature encoders: interrupts on both edges of A and B ----------- */
/* Motors 0..3 on port B: bits 2i (A) and 2i+1 (B), PCINT0..7 -> PCINT0_vect. */
#define ENC_B_PIN PINB
#define ENC_B_DDR DDRB
#define ENC_B_PORT PORTB
#define ENC_B_PCMSK PCMSK0
#define ENC_B_PCIE PCIE0
#define ENC_B_VECT PCINT0_vect
/* Motors 4..5 on port D bits 0..3 = INT0..INT3 (ISCn = 01: any logical change). */
#define ENC_D_PIN PIND
#define ENC_D_DDR DDRD
#define ENC_D_PORT PORTD
#define ENC_D_MASK 0x0Fu
#define ENC_D_EICRA (_BV(ISC00) | _BV(ISC10) | _BV(ISC20) | _BV(ISC30))
#define ENC_D_EIMSK (_BV(INT0) | _BV(INT1) | _BV(INT2) | _BV(INT3))
/* Encoder inputs have the internal pull-ups on (open-collector optical sensors). */
#define ENC_PULLUPS 1
/* bit i set negates motor i's count (swap here instead of swapping A and B). */
#ifndef ENC_INVERT_MASK
#define ENC_INVERT_MASK 0x00u
#endif

/* ---- limit switches ------------------------------------------------------ */
/* Motors 0..3 on port C (bit 2i lower, 2i+1 upper), motors 4..5 on port L bits 0..3.
 * Active low: a normally-open switch to GND closes at the limit; the internal
 * pull-ups keep an unconnected input "not at limit".  Build with
 * -DLIMIT_ACTIVE_LOW=0 for normally-closed switches (a cut wire then reads as
 * "at limit", the fail-safe choice; every unused input must be jumpered to GND). */
#define LIM_LO_PIN PINC
#define LIM_LO_DDR DDRC
#define LIM_LO_PORT PORTC
#define LIM_HI_PIN PINL
#define LIM_HI_DDR DDRL
#define LIM_HI_PORT PORTL
#define LIM_HI_MASK 0x0Fu
#ifndef LIMIT_ACTIVE_LOW
#define LIMIT_ACTIVE_LOW 1
#endif

/* ---- load cells on the ADC ------------------------------------------------ */
#define N_CELLS 6u
/* Channel i is read on ADC pin i (A0..A5): Lz Lx Ly Rz Rx Ry. */
#define CELL_ADC_FIRST 0u
/* AVCC reference (REFS0), prescaler 128: 125 kHz ADC clock, 13 clocks = 104 us a conversion,
 * all six channels in 624 us: every channel is fresh at each 1 kHz tick. */
#define ADC_REF_BITS _BV(REFS0)
#define ADC_PRESCALER_BITS (_BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0))
/* A bridge amplifier biased at mid-supply: raw = ADC - 512, so 0 g reads 0. */
#define CELL_ZERO_COUNTS 512
#define CELL_ADC_MAX 1023u

/* ---- diagnostics ----------------------------------------------------------- */
#define TICK_PORT PORTG
#define TICK_DDR DDRG
#define TICK_BIT PG2
#define ENABLED_PORT PORTG
#define ENABLED_DDR DDRG
#define ENABLED_BIT PG0
/* GPIOR0 marks the tick for the simavr harness: written TICK_MARK_START in
 * hal_sense() and TICK_MARK_END in hal_tick_end() (one cycle each, on hardware too). */
#define TICK_MARK_REG GPIOR0
#define TICK_MARK_START 1u
#define TICK_MARK_END 2u

#endif /* RHINO_AVR_PINS_H */
