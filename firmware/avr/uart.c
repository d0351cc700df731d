/*
 * uart.c - USART0 at BAUD (8N1, U2X, exact UBRR) with interrupt-driven ring buffers.
 *
 * RX: the receive-complete interrupt appends each byte to a 512-byte ring (2.5 ms of
 * continuous input at 2 Mbaud: the main loop drains it every wake-up, and one tick
 * takes well under that); a full ring drops the byte and counts it, and the framing
 * (SPEC 2.6) loses only the frame it was in.  TX: hal_uart_write() copies a whole
 * frame into a 512-byte ring and enables the data-register-empty interrupt, which
 * feeds UDR0 until the ring is empty.  512 bytes hold a TELEMETRY (82) plus an INFO
 * (189) and the NAKs and EVENTs one command can cause (config.h CFG_UART_*_SUGGESTED).
 * No flow control (SPEC 1).
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <string.h>
#include <util/atomic.h>

#include "avr_hal.h"
#include "hal.h"
#include "pins.h"

#define RX_SIZE 512u /* power of two, 256..65536 (the ISR masks the high byte) */
#define TX_SIZE 512u /* power of two, 256..65536 (the ISR masks the high byte) */
#define RX_MASK (RX_SIZE - 1u)
#define TX_MASK (TX_SIZE - 1u)

static uint8_t rx_buf[RX_SIZE] __attribute__((used));
volatile uint16_t uart_rx_head; /* written by the ISR */
volatile uint16_t uart_rx_tail; /* written by the main loop (atomically), read by the ISR */
static volatile uint16_t rx_overruns __attribute__((used));

static uint8_t tx_buf[TX_SIZE] __attribute__((used));
static volatile uint16_t tx_head __attribute__((used)); /* written by the main loop (atomically), read by the ISR */
static volatile uint16_t tx_tail __attribute__((used)); /* written by the ISR */

void uart_init(void)
{
    UBRR0 = UART_UBRR;
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

/* Receive complete: the byte into the RX ring; a full ring, a data overrun (DOR0) or a
 * framing error (FE0) counts in rx_overruns.  Assembly for the same reason as the UDRE
 * handler below (about 65 cycles instead of about 95).  Equivalent C:
 *     status = UCSR0A; b = UDR0; next = (uart_rx_head + 1) & RX_MASK;
 *     if (status & (DOR0 | FE0)) rx_overruns++;
 *     if (next == uart_rx_tail) { rx_overruns++; return; }
 *     rx_buf[uart_rx_head] = b; uart_rx_head = next; main_wake = 1;                                   */
#define RX_COUNT_OVERRUN                                                                      \
    "lds  r22, rx_overruns\n\t"                                                               \
    "subi r22, 0xFF\n\t"                                                                      \
    "sts  rx_overruns, r22\n\t"                                                               \
    "lds  r22, rx_overruns+1\n\t"                                                             \
    "sbci r22, 0xFF\n\t"                                                                      \
    "sts  rx_overruns+1, r22\n\t"
ISR(USART0_RX_vect, ISR_NAKED)
{
    __asm__ __volatile__(
        "push r24\n\t"
        "in   r24, __SREG__\n\t"
        "push r24\n\t"
        "push r22\n\t"
        "push r23\n\t"
        "push r25\n\t"
        "push r30\n\t"
        "push r31\n\t"
        "lds  r22, %[ucsra]\n\t"
        "lds  r23, %[udr]\n\t"
        "lds  r30, uart_rx_head\n\t"
        "lds  r31, uart_rx_head+1\n\t"
        "movw r24, r30\n\t"
        "adiw r24, 1\n\t"
        "andi r25, %[hmask]\n\t"
        "andi r22, %[errbits]\n\t"
        "breq 1f\n\t"
        RX_COUNT_OVERRUN
        "1:\n\t"
        "lds  r22, uart_rx_tail\n\t"
        "cp   r24, r22\n\t"
        "lds  r22, uart_rx_tail+1\n\t"
        "cpc  r25, r22\n\t"
        "breq 2f\n\t"
        "subi r30, lo8(-(rx_buf))\n\t"
        "sbci r31, hi8(-(rx_buf))\n\t"
        "st   Z, r23\n\t"
        "sts  uart_rx_head+1, r25\n\t"
        "sts  uart_rx_head, r24\n\t"
        "ldi  r22, 1\n\t"
        "sts  main_wake, r22\n\t"
        "rjmp 3f\n\t"
        "2:\n\t"
        RX_COUNT_OVERRUN
        "3:\n\t"
        "pop  r31\n\t"
        "pop  r30\n\t"
        "pop  r25\n\t"
        "pop  r23\n\t"
        "pop  r22\n\t"
        "pop  r24\n\t"
        "out  __SREG__, r24\n\t"
        "pop  r24\n\t"
        "reti\n\t" ::[ucsra] "n"(_SFR_MEM_ADDR(UCSR0A)),
        [udr] "n"(_SFR_MEM_ADDR(UDR0)), [errbits] "n"(_BV(DOR0) | _BV(FE0)),
        [hmask] "n"((RX_MASK >> 8) & 0xFFu));
}

/* Data register empty: one byte from the TX ring to UDR0, or UDRIE0 off when the ring is
 * empty.  At 2 Mbaud this runs once per 80 cycles while a frame goes out (82 times per
 * TELEMETRY), so it is written in assembly: 5 registers saved instead of the 12 (and
 * RAMPZ) of the compiler's prologue, about 60 cycles a byte instead of about 90.
 * Equivalent C:
 *     if (tx_tail == tx_head) { UCSR0B &= ~_BV(UDRIE0); return; }
 *     UDR0 = tx_buf[tx_tail]; tx_tail = (tx_tail + 1) & TX_MASK;                          */
ISR(USART0_UDRE_vect, ISR_NAKED)
{
    __asm__ __volatile__(
        "push r24\n\t"
        "in   r24, __SREG__\n\t"
        "push r24\n\t"
        "push r25\n\t"
        "push r30\n\t"
        "push r31\n\t"
        "lds  r30, tx_tail\n\t"
        "lds  r31, tx_tail+1\n\t"
        "lds  r24, tx_head\n\t"
        "lds  r25, tx_head+1\n\t"
        "cp   r30, r24\n\t"
        "cpc  r31, r25\n\t"
        "breq 1f\n\t"
        "movw r24, r30\n\t"
        "subi r30, lo8(-(tx_buf))\n\t"
        "sbci r31, hi8(-(tx_buf))\n\t"
        "ld   r30, Z\n\t"
        "sts  %[udr], r30\n\t"
        "adiw r24, 1\n\t"
        "andi r25, %[hmask]\n\t"
        "sts  tx_tail+1, r25\n\t"
        "sts  tx_tail, r24\n\t"
        "rjmp 2f\n\t"
        "1:\n\t"
        "lds  r24, %[ucsrb]\n\t"
        "andi r24, %[noudrie]\n\t"
        "sts  %[ucsrb], r24\n\t"
        "2:\n\t"
        "pop  r31\n\t"
        "pop  r30\n\t"
        "pop  r25\n\t"
        "pop  r24\n\t"
        "out  __SREG__, r24\n\t"
        "pop  r24\n\t"
        "reti\n\t" ::[udr] "n"(_SFR_MEM_ADDR(UDR0)),
        [ucsrb] "n"(_SFR_MEM_ADDR(UCSR0B)), [noudrie] "n"((uint8_t)~_BV(UDRIE0)),
        [hmask] "n"((TX_MASK >> 8) & 0xFFu));
}

uint16_t uart_rx_overruns(void)
{
    uint16_t n;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { n = rx_overruns; }
    return n;
}

uint16_t hal_uart_read(uint8_t *dst, uint16_t max)
{
    uint16_t head;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { head = uart_rx_head; }
    uint16_t tail = uart_rx_tail;
    uint16_t n = 0;
    while (tail != head && n < max) {
        dst[n++] = rx_buf[tail];
        tail = (uint16_t)((tail + 1u) & RX_MASK);
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { uart_rx_tail = tail; }
    return n;
}

uint16_t hal_uart_tx_free(void)
{
    uint16_t tail;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { tail = tx_tail; }
    return (uint16_t)((tail - tx_head - 1u) & TX_MASK);
}

void hal_uart_write(const uint8_t *src, uint16_t n)
{
    uint16_t head = tx_head;
    uint16_t first = (uint16_t)(TX_SIZE - head);
    if (first > n)
        first = n;
    memcpy(&tx_buf[head], src, first);
    memcpy(&tx_buf[0], src + first, (size_t)(n - first));
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        tx_head = (uint16_t)((head + n) & TX_MASK);
        UCSR0B |= _BV(UDRIE0);
    }
}
