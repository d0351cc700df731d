/*
 * core.c - the board logic of protocol/SPEC.md, portable C99, no heap, no hardware.
 *
 * It follows the Python reference device (virtual_rhino/model.py) rule for
 * rule, so that the two give the same bytes for the same host bytes in
 * lockstep: the state machine of SPEC 5.7, the watchdog (5.3), the latching
 * stop (4.7), clamping (4.6), NAKs with at most one BAD_STATE NAK per
 * telemetry period, the header sequence rule (3.2, in rx.c), the telemetry
 * scheduler on absolute deadlines (5.8) or in lockstep (5.5), statistics.
 *
 * It implements SPEC 1.1 (change log, section 9), where it differs from the 1.0 model:
 *   - a valid frame (restarts the 1 s streaming pause) is any frame with framing,
 *     CRC and header version right, whatever the answer (NAK, sequence drop);
 *   - the stale rule: a SET_VOLTAGES must answer a TELEMETRY sent at or after the
 *     ENABLE was acted on, telemetry_seq 0 is never valid, u32 serial-number
 *     arithmetic; telemetry_seq wraps from 2^32 - 1 to 1; in lockstep the one
 *     answer to the pre-ENABLE TELEMETRY advances time, unapplied, without NAK;
 *   - turnaround_us is 0 in lockstep; INFO carries proto_minor 1.
 *
 * Time: `now` is hal_time_us(); device time ("dev", "t") is now - boot time in
 * real time, the core's own counter in lockstep.  All times are u32 and
 * compared through signed differences, so they may wrap.
 */
#include "core.h"

#include <string.h>

#include "codec.h"
#include "hal.h"
#include "rx.h"

#ifndef IDLE_BATCH_US               /* real time, nothing observable: ticks in batches (as model.py); */
#define IDLE_BATCH_US 50000ul       /* a board that gains nothing from batching sets 0 (tick every period) */
#endif
#define MAX_CATCH_UP_US 10000000ul  /* more than this late (suspended): skip ticks, do not replay */
#define FAULT_WATCHDOG 1u

#if CFG_INFO_MAX_PAYLOAD > CFG_MAX_PAYLOAD
#error "CFG_MAX_RATES/MOTORS/CELLS make INFO larger than the 248-byte payload limit (SPEC 4.2)"
#endif
#if CFG_MAX_MOTORS > 8
#error "TELEMETRY limits is a u16 with two bits per motor: at most 8 motors (SPEC 4.10)"
#endif
#if (CFG_SENT_RING & (CFG_SENT_RING - 1u)) != 0
#error "CFG_SENT_RING must be a power of 2"
#endif
#if CFG_MAX_MOTORS > RH_CAP_MOTORS || CFG_MAX_CELLS > RH_CAP_CELLS || CFG_MAX_RATES > RH_CAP_RATES
#error "codec capacities smaller than the board limits"
#endif

static const hal_board_t *B;
static rh_rx_t rx;
static rh_msg_t tx;                   /* the message being sent */
static uint8_t raw[CFG_MAX_RAW];      /* unstuffed frame being sent */
static uint8_t wire[CFG_MAX_WIRE];    /* stuffed frame being sent */
static uint8_t tlm_raw[CFG_MAX_RAW];  /* latest TELEMETRY, unstuffed (lockstep re-send, 5.5) */
static uint16_t tlm_len;              /* its payload length */
static core_stats_t stats;
static hal_sense_t sense;             /* this period's inputs */

static struct {
    uint8_t booted, lockstep, state, fault;
    uint8_t hello_seen, silent, prev_tlm_enabled, clamped, bad_state_nak_valid;
    uint16_t rate_hz, limits, sat_mask, tx_seq, lim_mask, cell_mask;
    uint32_t t0;            /* boot time, clock */
    uint32_t dev_us;        /* lockstep device time */
    uint32_t period_us, watchdog_us;
    uint32_t next_tick, last_tick;    /* device time */
    uint32_t last_rx, last_tlm_wall;  /* clock */
    uint32_t tlm_seq, applied_seq, turnaround_us, last_feed, first_enabled_tlm, bad_state_nak_seq;
    uint32_t own_rejects;   /* refusals by the core (NAKs it chose, suppressed BAD_STATE NAKs) */
    uint32_t sent_seq[CFG_SENT_RING], sent_t[CFG_SENT_RING]; /* seq 0 is never sent: an empty slot */
    int16_t cmd_mv[CFG_MAX_MOTORS], eff_mv[CFG_MAX_MOTORS];
} S;

/* ---- small helpers -------------------------------------------------------- */
static uint8_t before(uint32_t a, uint32_t b) { return (int32_t)(a - b) < 0; } /* a < b, wrap-safe */

/* telemetry_seq after `seq`: +1, and 2^32 - 1 is followed by 1 (0 is never sent, SPEC 1.1 4.10). */
static uint32_t next_seq(uint32_t seq) { return seq == 0xFFFFFFFFul ? 1u : seq + 1u; }

static uint8_t at_or_after(uint32_t a, uint32_t b) { return (uint32_t)(a - b) < 0x80000000ul; }

uint8_t core_command_is_current(uint32_t telemetry_seq, uint32_t anchor, uint32_t last, uint32_t applied_seq) {
    return (uint8_t)(telemetry_seq != 0u && at_or_after(telemetry_seq, anchor) && at_or_after(last, telemetry_seq) &&
                     (applied_seq == 0u || at_or_after(telemetry_seq, applied_seq)));
}

static uint32_t now_dev(uint32_t now) { return S.lockstep ? S.dev_us : (uint32_t)(now - S.t0); }

static uint8_t streaming(uint32_t now) {
    if (!S.hello_seen) return 0;
    if (!S.silent && (uint32_t)(now - S.last_rx) >= CFG_SILENCE_PAUSE_US) S.silent = 1; /* latched: no wrap */
    return (uint8_t)!S.silent;
}

static void valid_frame(uint32_t now) {
    S.last_rx = now;
    S.silent = 0;
}

/* ---- output ---------------------------------------------------------------- */
static void send_wire(uint16_t n) {
    if (n == 0) return;
    if (hal_uart_tx_free() < n) {
        stats.tx_dropped++;
        return;
    }
    hal_uart_write(wire, n);
    stats.bytes_out += n;
}

static void send_tx(void) {
    int16_t n = rh_payload_pack(&tx, raw + CFG_HEADER_BYTES);
    if (n < 0) return;
    send_wire(rh_frame_finish(raw, tx.type, S.tx_seq++, (uint16_t)n, wire));
}

static void ack(uint8_t type, uint16_t seq) {
    tx.type = RH_T_ACK;
    tx.u.ack.acked_type = type;
    tx.u.ack.acked_seq = seq;
    send_tx();
}

static void nak(uint8_t type, uint16_t seq, uint8_t code, uint8_t count) {
    if (count) {
        S.own_rejects++;
        switch (code) {
        case RH_NAK_BAD_VERSION: stats.refusals[CORE_REF_VERSION]++; break;
        case RH_NAK_BAD_LENGTH: stats.refusals[CORE_REF_LENGTH]++; break;
        case RH_NAK_BAD_STATE: stats.refusals[CORE_REF_BAD_STATE]++; break;
        case RH_NAK_BAD_VALUE: stats.refusals[CORE_REF_BAD_VALUE]++; break;
        default: stats.refusals[CORE_REF_STALE_COMMAND]++; break;
        }
    }
    stats.naks_sent++;
    tx.type = RH_T_NAK;
    tx.u.nak.rejected_type = type;
    tx.u.nak.rejected_seq = seq;
    tx.u.nak.code = code;
    send_tx();
}

static void event(uint8_t code, uint8_t severity, uint8_t arg, uint32_t value, uint32_t t) {
    tx.type = RH_T_EVENT;
    tx.u.event.code = code;
    tx.u.event.severity = severity;
    tx.u.event.state = S.state;
    tx.u.event.arg = arg;
    tx.u.event.device_time_us = t;
    tx.u.event.value = value;
    send_tx();
}

/* ---- outputs ----------------------------------------------------------------- */
/* Effective outputs: the command, zero into an active travel limit (5.6); to the HAL when they change. */
static void update_outputs(uint32_t t, uint8_t force) {
    uint8_t i, changed = force;
    for (i = 0; i < B->n_motors; i++) {
        int16_t v = S.cmd_mv[i];
        if ((v < 0 && ((S.limits >> (2 * i)) & 1u)) || (v > 0 && ((S.limits >> (2 * i + 1)) & 1u))) v = 0;
        if (v != S.eff_mv[i]) {
            S.eff_mv[i] = v;
            changed = 1;
        }
    }
    if (changed) hal_motors_set(S.eff_mv, t);
}

static void zero_outputs(uint32_t t) {
    memset(S.cmd_mv, 0, sizeof S.cmd_mv);
    S.clamped = 0;
    update_outputs(t, 0);
}

/* ---- the period tick ------------------------------------------------------------ */
static void tick(uint32_t t) {
    uint16_t lim;
    S.last_tick = t;
    stats.ticks++;
    hal_sense(t, &sense);
    lim = (uint16_t)(sense.limits & S.lim_mask);
    if (lim != S.limits) {
        uint16_t rising = (uint16_t)(lim & ~S.limits);
        uint8_t bit;
        S.limits = lim;
        for (bit = 0; bit < 2 * B->n_motors; bit++)
            if ((rising >> bit) & 1u) event(RH_EV_LIMIT_HIT, RH_SEV_WARNING, (uint8_t)(bit >> 1), bit & 1u, t);
        update_outputs(t, 0);
    }
    if (S.state == CORE_ENABLED && (int32_t)(t - S.last_feed) >= (int32_t)S.watchdog_us) {
        S.state = CORE_FAULTED;
        S.fault = FAULT_WATCHDOG;
        zero_outputs(t);
        event(RH_EV_WATCHDOG_TRIPPED, RH_SEV_FAULT, 0, t - S.last_feed, t);
    }
    hal_motors_set(S.eff_mv, t); /* refresh once per tick (hal.h) */
    hal_tick_end(t, S.state, S.fault, S.eff_mv);
}

static void send_telemetry(uint32_t t, uint32_t now) {
    rh_telemetry_t *m = &tx.u.telemetry;
    uint32_t seq = next_seq(S.tlm_seq);
    uint16_t status = S.lockstep ? RH_ST_LOCKSTEP : 0u, sat;
    uint8_t i, slot;
    S.tlm_seq = seq;
    if (S.state == CORE_ENABLED) {
        status |= RH_ST_ENABLED;
        if (S.prev_tlm_enabled && S.applied_seq != seq - 1u) {
            status |= RH_ST_CMD_LATE;
            stats.late_cycles++;
        }
        if (S.clamped) status |= RH_ST_CLAMPED;
        S.prev_tlm_enabled = 1;
    } else {
        if (S.state == CORE_STOPPED) status |= RH_ST_STOP_LATCHED;
        S.prev_tlm_enabled = 0;
    }
    if (S.fault) status |= RH_ST_FAULT_LATCHED;
    if (S.limits) status |= RH_ST_LIMIT_ACTIVE;
    sat = (uint16_t)(sense.cell_saturated & S.cell_mask);
    if (sat) {
        uint16_t rising = (uint16_t)(sat & ~S.sat_mask);
        status |= RH_ST_CELL_SATURATED;
        for (i = 0; i < B->n_cells; i++)
            if ((rising >> i) & 1u)
                event(RH_EV_CELL_SATURATED, RH_SEV_WARNING, i, (uint16_t)sense.cell_raw[i], t);
    }
    S.sat_mask = sat;
    tx.type = RH_T_TELEMETRY;
    m->device_time_us = t;
    m->telemetry_seq = seq;
    m->applied_seq = S.applied_seq;
    m->turnaround_us = S.turnaround_us;
    m->status = status;
    m->rx_errors = core_rx_errors();
    m->limits = S.limits;
    m->state = S.state;
    m->fault = S.fault;
    m->n_motors = B->n_motors;
    m->n_cells = B->n_cells;
    for (i = 0; i < B->n_motors; i++) {
        m->encoder_counts[i] = sense.encoder_counts[i];
        m->applied_mv[i] = S.eff_mv[i];
    }
    for (i = 0; i < B->n_cells; i++) m->cell_raw[i] = sense.cell_raw[i];
    tlm_len = (uint16_t)rh_payload_pack(&tx, tlm_raw + CFG_HEADER_BYTES);
    slot = (uint8_t)(seq & (CFG_SENT_RING - 1u));
    S.sent_seq[slot] = seq;
    /* "sending" (4.10): the moment the frame is handed to the transmitter, on the device clock */
    S.sent_t[slot] = S.lockstep ? t : (uint32_t)(hal_time_us() - S.t0);
    S.last_tlm_wall = now;
    stats.telemetry_sent++;
    send_wire(rh_frame_finish(tlm_raw, RH_T_TELEMETRY, S.tx_seq++, tlm_len, wire));
}

/* Lockstep (5.5): the latest TELEMETRY again, same payload, next header seq. */
static void resend_telemetry(uint32_t now) {
    S.last_tlm_wall = now;
    stats.telemetry_sent++;
    send_wire(rh_frame_finish(tlm_raw, RH_T_TELEMETRY, S.tx_seq++, tlm_len, wire));
}

static void lockstep_step(uint32_t now) {
    uint32_t t = S.dev_us + S.period_us;
    S.dev_us = t;
    tick(t);
    send_telemetry(t, now);
}

static void run_ticks(uint32_t now) {
    uint32_t dev = (uint32_t)(now - S.t0);
    int32_t behind = (int32_t)(dev - S.next_tick);
    if (behind > (int32_t)MAX_CATCH_UP_US) S.next_tick += ((uint32_t)behind / S.period_us) * S.period_us;
    while (!before(dev, S.next_tick)) {
        uint32_t t = S.next_tick;
        S.next_tick = t + S.period_us;
        tick(t);
        if (before(dev, S.next_tick) && streaming(now)) send_telemetry(t, now);
    }
}

static void boot(uint32_t now) {
    S.booted = 1;
    S.t0 = now;
    S.next_tick = S.period_us;
    S.state = CORE_DISABLED; /* the self-test is instantaneous */
    event(RH_EV_BOOT, RH_SEV_INFO, 0, 0, S.last_tick);
}

/* ---- commands ------------------------------------------------------------------ */
static void on_set_voltages(uint16_t hseq, const rh_set_voltages_t *sv, uint32_t now) {
    uint32_t ts = sv->telemetry_seq, dev;
    uint8_t answers_latest, i, slot, clamped = 0;
    int16_t lim = (int16_t)B->voltage_limit_mv;
    if (sv->n != B->n_motors) {
        nak(RH_T_SET_VOLTAGES, hseq, RH_NAK_BAD_LENGTH, 1);
        return;
    }
    answers_latest = (uint8_t)(ts == S.tlm_seq && ts != 0u);
    if (S.state != CORE_ENABLED) {
        if (S.lockstep && answers_latest) {
            lockstep_step(now); /* advances time without being applied, no NAK (5.5) */
            return;
        }
        if (S.bad_state_nak_valid && S.bad_state_nak_seq == S.tlm_seq) {
            S.own_rejects++; /* refused, but at most one BAD_STATE NAK per period (4.6) */
            stats.refusals[CORE_REF_THROTTLED]++;
        } else {
            S.bad_state_nak_valid = 1;
            S.bad_state_nak_seq = S.tlm_seq;
            nak(RH_T_SET_VOLTAGES, hseq, RH_NAK_BAD_STATE, 1);
        }
        return;
    }
    /* The stale rule (SPEC 1.1, 4.6): answering the TELEMETRY sent before the ENABLE (or seq 0), newer
     * than the last TELEMETRY sent, or older than the command applied: NAK STALE, not applied. */
    if (!core_command_is_current(ts, S.first_enabled_tlm, S.tlm_seq, S.applied_seq)) {
        if (S.lockstep && answers_latest) {
            /* the one answer to the pre-ENABLE TELEMETRY: not applied, not NAKed, but the clock tick (5.5) */
            lockstep_step(now);
            return;
        }
        nak(RH_T_SET_VOLTAGES, hseq, RH_NAK_STALE, 1);
        return;
    }
    dev = now_dev(now);
    for (i = 0; i < B->n_motors; i++) {
        int16_t v = sv->voltages_mv[i];
        if (v > lim) {
            v = lim;
            clamped = 1;
        } else if (v < -lim) {
            v = (int16_t)-lim;
            clamped = 1;
        }
        S.cmd_mv[i] = v;
    }
    S.clamped = clamped;
    S.applied_seq = ts;
    slot = (uint8_t)(ts & (CFG_SENT_RING - 1u));
    if (S.lockstep || S.sent_seq[slot] != ts) {
        S.turnaround_us = 0; /* lockstep: 0 (1.1 rule c) */
    } else {
        int32_t d = (int32_t)(dev - S.sent_t[slot]);
        S.turnaround_us = d > 0 ? (uint32_t)d : 0u;
    }
    S.last_feed = dev;
    update_outputs(dev, 1); /* every applied command reaches the HAL, changed or not (hal.h) */
    if (S.lockstep && answers_latest) lockstep_step(now);
}

static void on_command(uint8_t type, uint16_t hseq, const rh_msg_t *m, uint32_t now) {
    uint8_t state = S.state;
    uint32_t dev = now_dev(now);
    switch (type) {
    case RH_T_HELLO: {
        uint8_t again;
        if (m->u.hello.proto_major != CFG_PROTO_MAJOR) {
            nak(type, hseq, RH_NAK_BAD_VERSION, 1);
            return;
        }
        again = S.hello_seen;
        S.hello_seen = 1;
        tx.type = RH_T_INFO;
        {
            rh_info_t *f = &tx.u.info;
            uint8_t i;
            memset(f, 0, sizeof *f);
            f->proto_major = CFG_PROTO_MAJOR;
            f->proto_minor = CFG_PROTO_MINOR;
            f->device_kind = B->device_kind;
            f->flags = S.lockstep ? 1u : 0u;
            f->firmware[0] = CFG_FW_MAJOR;
            f->firmware[1] = CFG_FW_MINOR;
            f->firmware[2] = CFG_FW_PATCH;
            memcpy(f->serial, B->serial, sizeof f->serial);
            f->voltage_limit_mv = B->voltage_limit_mv;
            f->watchdog_default_ms = B->watchdog_default_ms;
            f->n_rates = B->n_rates;
            for (i = 0; i < B->n_rates; i++) f->rates_hz[i] = B->rates_hz[i];
            f->n_motors = B->n_motors;
            for (i = 0; i < B->n_motors; i++) {
                memcpy(f->motors[i].name, B->motors[i].name, 8);
                f->motors[i].counts_per_rad_milli = B->motors[i].counts_per_rad_milli;
            }
            f->n_cells = B->n_cells;
            for (i = 0; i < B->n_cells; i++) {
                memcpy(f->cells[i].name, B->cells[i].name, 6);
                f->cells[i].counts_per_gram_milli = B->cells[i].counts_per_gram_milli;
                f->cells[i].range_g = B->cells[i].range_g;
            }
        }
        send_tx();
        if (again) event(RH_EV_LINK_RESET, RH_SEV_INFO, 0, 0, dev);
        if (S.lockstep) {
            if (S.tlm_seq) {
                resend_telemetry(now);
            } else {
                tick(S.dev_us);
                send_telemetry(S.dev_us, now);
            }
        }
        return;
    }
    case RH_T_PING:
        tx.type = RH_T_PONG;
        tx.u.pong.token = m->u.ping.token;
        tx.u.pong.device_time_us = dev;
        send_tx();
        return;
    case RH_T_STOP:
        S.state = CORE_STOPPED;
        zero_outputs(dev);
        ack(type, hseq);
        event(RH_EV_STOP_LATCHED, RH_SEV_WARNING, state, 0, dev);
        return;
    case RH_T_ENABLE:
        if (state == CORE_DISABLED) {
            memset(S.cmd_mv, 0, sizeof S.cmd_mv);
            S.clamped = 0;
            S.applied_seq = 0;
            S.turnaround_us = 0;
            S.prev_tlm_enabled = 0;
            S.last_feed = dev;
            S.first_enabled_tlm = next_seq(S.tlm_seq); /* the anchor of the stale rule (1.1, 4.6) */
            update_outputs(dev, 0);
            ack(type, hseq);
            S.state = CORE_ENABLED;
            event(RH_EV_STATE_CHANGED, RH_SEV_INFO, state, 0, dev);
        } else if (state == CORE_ENABLED) {
            ack(type, hseq);
        } else {
            nak(type, hseq, RH_NAK_BAD_STATE, 1);
        }
        return;
    case RH_T_DISABLE:
        ack(type, hseq);
        if (state == CORE_ENABLED) {
            zero_outputs(dev);
            S.state = CORE_DISABLED;
            event(RH_EV_STATE_CHANGED, RH_SEV_INFO, state, 0, dev);
        }
        return;
    case RH_T_CLEAR:
        ack(type, hseq);
        if (state == CORE_STOPPED || state == CORE_FAULTED) {
            S.state = CORE_DISABLED;
            S.fault = 0;
            event(RH_EV_CLEARED, RH_SEV_INFO, state, 0, dev);
        }
        return;
    case RH_T_CONFIGURE: {
        uint16_t rate = m->u.configure.telemetry_rate_hz, wd = m->u.configure.watchdog_ms;
        uint8_t i, known = 0;
        for (i = 0; i < B->n_rates; i++)
            if (B->rates_hz[i] == rate) known = 1;
        if (state != CORE_DISABLED) {
            nak(type, hseq, RH_NAK_BAD_STATE, 1);
        } else if (!known || wd < CFG_WATCHDOG_MIN_MS || wd > CFG_WATCHDOG_MAX_MS ||
                   (uint32_t)wd * rate < 2000u) { /* wd >= 2000 / rate, compared exactly (4.3) */
            nak(type, hseq, RH_NAK_BAD_VALUE, 1);
        } else {
            S.rate_hz = rate;
            S.period_us = 1000000ul / rate;
            S.watchdog_us = (uint32_t)wd * 1000u;
            S.next_tick = S.last_tick + S.period_us; /* the next TELEMETRY is the first at the new rate */
            ack(type, hseq);
        }
        return;
    }
    default:
        return; /* unreachable: the receiver accepts only host-to-device types */
    }
}

static void on_byte(uint8_t b, uint32_t now) {
    uint32_t valid_before = rx.valid;
    uint8_t r = rh_rx_push(&rx, b);
    if (rx.valid != valid_before) valid_frame(now); /* SPEC 1.1 (5.2): CRC and version right, whatever next */
    if (r == RH_RX_NONE) return;
    if (r == RH_RX_REJECTED) {
        uint8_t code = rx.reason == RH_REJ_VERSION ? RH_NAK_BAD_VERSION
                       : rx.reason == RH_REJ_LENGTH ? RH_NAK_BAD_LENGTH
                                                    : RH_NAK_UNKNOWN_TYPE;
        nak(rx.type, rx.seq, code, 0); /* counted by the receiver */
        return;
    }
    if (rx.type == RH_T_SET_VOLTAGES)
        on_set_voltages(rx.seq, &rx.msg.u.set_voltages, now);
    else
        on_command(rx.type, rx.seq, &rx.msg, now);
}

/* ---- entry points ---------------------------------------------------------------- */
void core_init(void) {
    uint8_t i;
    B = hal_board();
    memset(&S, 0, sizeof S);
    memset(&stats, 0, sizeof stats);
    memset(&sense, 0, sizeof sense);
    rh_rx_init(&rx, RH_ACCEPT_DEVICE, 1);
    S.lockstep = B->lockstep ? 1u : 0u;
    S.state = CORE_POWER_UP;
    S.rate_hz = B->rates_hz[B->n_rates - 1u];
    if (B->initial_rate_hz)
        for (i = 0; i < B->n_rates; i++)
            if (B->rates_hz[i] == B->initial_rate_hz) S.rate_hz = B->initial_rate_hz;
    S.period_us = 1000000ul / S.rate_hz;
    S.watchdog_us = (uint32_t)(B->initial_watchdog_ms ? B->initial_watchdog_ms : B->watchdog_default_ms) * 1000u;
    S.lim_mask = (uint16_t)((1ul << (2u * B->n_motors)) - 1u);
    S.cell_mask = (uint16_t)((1ul << B->n_cells) - 1u);
    S.first_enabled_tlm = 1;
}

void core_run(uint32_t now) {
    uint8_t buf[32];
    uint16_t n, i;
    if (!S.booted) boot(now);
    if (!S.lockstep) run_ticks(now);
    while ((n = hal_uart_read(buf, sizeof buf)) > 0) {
        /* Bytes are stamped when read, not with the `now` this call began at: the ticks above may
         * have taken a while, and a command must never look decoded before its TELEMETRY was sent. */
        now = hal_time_us();
        if (!S.lockstep) run_ticks(now); /* ticks due before the bytes' time come first (model.py receive) */
        stats.bytes_in += n;
        for (i = 0; i < n; i++) on_byte(buf[i], now);
    }
    if (S.lockstep && S.tlm_seq && streaming(now) && (uint32_t)(now - S.last_rx) >= CFG_RESEND_AFTER_US &&
        (uint32_t)(now - S.last_tlm_wall) >= CFG_RESEND_AFTER_US)
        resend_telemetry(now);
}

uint32_t core_next_deadline_us(uint8_t *none) {
    uint32_t due;
    *none = 0;
    if (!S.booted) return 0;
    if (!S.lockstep) {
        due = S.t0 + S.next_tick;
        if (S.state == CORE_ENABLED || (S.hello_seen && !S.silent && before(due, S.last_rx + CFG_SILENCE_PAUSE_US)))
            return due;
        return due + IDLE_BATCH_US; /* nothing observable: tick in batches, core_run() catches up */
    }
    if (!S.tlm_seq || !S.hello_seen || S.silent) {
        *none = 1;
        return 0;
    }
    due = (before(S.last_rx, S.last_tlm_wall) ? S.last_tlm_wall : S.last_rx) + CFG_RESEND_AFTER_US;
    if (before(due, S.last_rx + CFG_SILENCE_PAUSE_US)) return due;
    *none = 1;
    return 0;
}

uint8_t core_state(void) { return S.state; }
uint8_t core_fault(void) { return S.fault; }
uint32_t core_telemetry_seq(void) { return S.tlm_seq; }
uint32_t core_device_time_us(void) { return S.last_tick; }
uint32_t core_period_us(void) { return S.period_us; }
uint32_t core_next_tick_us(void) { return S.lockstep ? S.dev_us + S.period_us : S.next_tick; }
uint16_t core_rx_errors(void) { return (uint16_t)(rh_rx_rejected_total(&rx) + S.own_rejects); }

const core_stats_t *core_stats(void) {
    uint8_t i;
    for (i = 0; i < CORE_REJ_COUNT; i++) stats.rejects[i] = rx.rejected[i];
    stats.frames_accepted = rx.accepted;
    stats.lost = rx.lost;
    stats.refused = S.own_rejects;
    return &stats;
}
