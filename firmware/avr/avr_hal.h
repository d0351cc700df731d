/*
 * avr_hal.h - internals shared by the files of the ATmega2560 HAL (not the core's business:
 * the core sees only firmware/core/hal.h).
 */
#ifndef RHINO_AVR_HAL_H
#define RHINO_AVR_HAL_H

#include <stdint.h>

/* clock.c: Timer1 free-running at F_CPU/8 (0.5 us), the device clock. */
void clock_init(void);
/* hal_time_us() with interrupts already disabled (the main loop's sleep decision). */
uint32_t clock_now_us_locked(void);
/* 1 after a compare-A, overflow or UART RX interrupt; the main loop clears it, then checks. */
extern volatile uint8_t main_wake;
/* Arm the Timer1 compare-A wake-up `delta_us` (> 0, < 32768) from now, or disarm it (0). */
void clock_arm_wake_locked(uint32_t delta_us);

/* uart.c: USART0 with interrupt-driven ring buffers. */
void uart_init(void);
/* The RX ring's indices (uart.c), for uart_rx_pending(). */
extern volatile uint16_t uart_rx_head, uart_rx_tail;
/* 1 if received bytes wait in the ring; call with interrupts disabled (16-bit reads).
 * Inline: the main loop asks after every wake-up (about 110 a period). */
static inline uint8_t uart_rx_pending(void) { return uart_rx_head != uart_rx_tail; }
/* Bytes lost because the rx ring was full, or by a hardware overrun (DOR0), or framing errors (FE0). */
uint16_t uart_rx_overruns(void);

/* io.c: motors, encoders, limits, load cells, diagnostics. */
void io_init(void);
/* Invalid quadrature transitions (both lines changed between two interrupts), per motor. */
uint8_t io_encoder_errors(uint8_t motor);

/* board.c */
void board_init(void);

#endif /* RHINO_AVR_HAL_H */
