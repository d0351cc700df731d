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

#define RX_SIZE 512u /* power of two */
#define TX_SIZE 512u /* power of two */
#define RX_MASK (RX_SIZE - 1u)
#define TX_MASK (TX_SIZE - 1u)

static uint8_t rx_buf[RX_SIZE];
static volatile uint16_t rx_head; /* written by the ISR */
static volatile uint16_t rx_tail; /* written by the main loop (atomically), read by the ISR */
static volatile uint16_t rx_overruns;

static uint8_t tx_buf[TX_SIZE];
static volatile uint16_t tx_head; /* written by the main loop (atomically), read by the ISR */
static volatile uint16_t tx_tail; /* written by the ISR */

void uart_init(void)
{
    UBRR0 = UART_UBRR;
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

ISR(USART0_RX_vect)
{
    uint8_t status = UCSR0A;
    uint8_t b = UDR0;
    uint16_t head = rx_head;
    uint16_t next = (uint16_t)((head + 1u) & RX_MASK);
    if (status & (_BV(DOR0) | _BV(FE0)))
        rx_overruns++; /* the byte (or one before it) is damaged: the CRC will catch the frame */
    if (next == rx_tail) {
        rx_overruns++;
        return;
    }
    rx_buf[head] = b;
    rx_head = next;
}

ISR(USART0_UDRE_vect)
{
    uint16_t tail = tx_tail;
    if (tail == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tail];
    tx_tail = (uint16_t)((tail + 1u) & TX_MASK);
}

uint8_t uart_rx_pending(void) { return rx_head != rx_tail; }

uint16_t uart_rx_overruns(void)
{
    uint16_t n;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { n = rx_overruns; }
    return n;
}

uint16_t hal_uart_read(uint8_t *dst, uint16_t max)
{
    uint16_t head;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { head = rx_head; }
    uint16_t tail = rx_tail;
    uint16_t n = 0;
    while (tail != head && n < max) {
        dst[n++] = rx_buf[tail];
        tail = (uint16_t)((tail + 1u) & RX_MASK);
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { rx_tail = tail; }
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
