/*
 * hal_test.c - a HAL made of plain variables, for driving the core from Python (ctypes).
 *
 * Built into build/lib/librhinofw.so with the core (make lib).  The test sets the board,
 * the clock, the received bytes and the sensor readings, calls core_run(), and reads what
 * the core transmitted and drove.  Nothing here is used by a real board.
 */
#include <string.h>

#include "../core/core.h"
#include "../core/hal.h"

#define TEST_RX_BYTES 65536u
#define TEST_TX_BYTES 65536u

static hal_board_t test_board;
static uint32_t test_now_us;
static uint8_t rx_buf[TEST_RX_BYTES];
static uint32_t rx_len, rx_pos;
static uint8_t tx_buf[TEST_TX_BYTES];
static uint32_t tx_len;
static uint16_t tx_free = 0xFFFFu;
static hal_sense_t test_sense;
static int16_t motors_mv[CFG_MAX_MOTORS];
static uint32_t motors_calls, motors_t, sense_calls, sense_t, tick_end_calls;

/* ---- the test's side ---- */
hal_board_t *hal_test_board(void) { return &test_board; }
void hal_test_set_time(uint32_t now_us) { test_now_us = now_us; }
void hal_test_set_sense(const hal_sense_t *s) { test_sense = *s; }
void hal_test_set_tx_free(uint16_t n) { tx_free = n; }
uint32_t hal_test_sizeof_board(void) { return (uint32_t)sizeof(hal_board_t); }
uint32_t hal_test_sizeof_sense(void) { return (uint32_t)sizeof(hal_sense_t); }

/* Queue bytes "received from the host"; returns how many were taken. */
uint32_t hal_test_feed(const uint8_t *p, uint32_t n) {
    if (rx_pos == rx_len) rx_pos = rx_len = 0;
    if (n > TEST_RX_BYTES - rx_len) n = TEST_RX_BYTES - rx_len;
    memcpy(rx_buf + rx_len, p, n);
    rx_len += n;
    return n;
}

/* Take what the core transmitted since the last call. */
uint32_t hal_test_take(uint8_t *dst, uint32_t max) {
    uint32_t n = tx_len < max ? tx_len : max;
    memcpy(dst, tx_buf, n);
    memmove(tx_buf, tx_buf + n, tx_len - n);
    tx_len -= n;
    return n;
}

const int16_t *hal_test_motors(void) { return motors_mv; }
uint32_t hal_test_motors_calls(void) { return motors_calls; }
uint32_t hal_test_motors_time(void) { return motors_t; }
uint32_t hal_test_sense_calls(void) { return sense_calls; }
uint32_t hal_test_sense_time(void) { return sense_t; }
uint32_t hal_test_tick_end_calls(void) { return tick_end_calls; }

void hal_test_reset(void) {
    rx_len = rx_pos = tx_len = 0;
    tx_free = 0xFFFFu;
    memset(motors_mv, 0, sizeof motors_mv);
    motors_calls = sense_calls = tick_end_calls = 0;
}

/* ---- the HAL ---- */
const hal_board_t *hal_board(void) { return &test_board; }
uint32_t hal_time_us(void) { return test_now_us; }

uint16_t hal_uart_read(uint8_t *dst, uint16_t max) {
    uint32_t n = rx_len - rx_pos;
    if (n > max) n = max;
    memcpy(dst, rx_buf + rx_pos, n);
    rx_pos += n;
    return (uint16_t)n;
}

uint16_t hal_uart_tx_free(void) {
    uint32_t room = TEST_TX_BYTES - tx_len;
    return (uint16_t)(room < tx_free ? room : tx_free);
}

void hal_uart_write(const uint8_t *src, uint16_t n) {
    memcpy(tx_buf + tx_len, src, n);
    tx_len += n;
}

void hal_motors_set(const int16_t *mv, uint32_t dev_time_us) {
    memcpy(motors_mv, mv, sizeof(int16_t) * test_board.n_motors);
    motors_t = dev_time_us;
    motors_calls++;
}

void hal_sense(uint32_t dev_time_us, hal_sense_t *out) {
    *out = test_sense;
    sense_t = dev_time_us;
    sense_calls++;
}

void hal_tick_end(uint32_t dev_time_us, uint8_t state, uint8_t fault, const int16_t *applied_mv) {
    (void)dev_time_us; (void)state; (void)fault; (void)applied_mv;
    tick_end_calls++;
}

/* Layout checks for the ctypes mirror (tests/firmware/fwcore.py). */
#include "../core/codec.h"
#include "../core/rx.h"
uint32_t hal_test_sizeof_msg(void) { return (uint32_t)sizeof(rh_msg_t); }
uint32_t hal_test_sizeof_rx(void) { return (uint32_t)sizeof(rh_rx_t); }
uint32_t hal_test_sizeof_stats(void) { return (uint32_t)sizeof(core_stats_t); }
