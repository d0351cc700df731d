/*
 * rhino_simavr.c - run the AVR board firmware (the .elf that is flashed, unmodified) in
 * simavr, with its USART0 on a pseudo-terminal and its pins driven by a motor model.
 *
 *   rhino-simavr [--firmware ELF] [--link PATH] [--scene NAME] [--seed N] [--lockstep]
 *                [--rate HZ] [--stats FILE] [--encoder-stress HZ] [--quiet]
 *
 * Prints `PTY /dev/pts/N` as its first stdout line (like virtual-rhino), then serves
 * until SIGTERM/SIGINT.  The host's `spawn:?device=simavr` starts it.
 *
 * What the harness does, per piece of the board (pin map: firmware/avr/pins.h):
 *   USART0   bytes from the pty go to the UART input at the rate simavr's UART accepts
 *            them (its XON/XOFF signals, 64-byte fifo, one byte per frame time at the
 *            UBRR the firmware set); bytes the UART sends go to the pty.
 *   PWM/DIR  every 100 us of simulated time the model reads each channel's duty
 *            (OCRnx / ICRn of Timer3 and Timer4) and direction bit (PORTA), volts =
 *            +-duty * 12 V, and integrates a first-order DC motor per joint:
 *            speed' = (K V - speed) / tau, K = 0.1 rad/(V s), tau = 0.1 s (DESIGN.md 1),
 *            between the hard stops of virtual_rhino/physics/constants.py.
 *   encoders the joint angle times counts/rad (the numbers INFO reports) is the target
 *            count; a pump per encoder drives A/B through the Gray sequence toward it,
 *            one edge at a time, at most ENC_MAX_EDGE_HZ, on the interrupt pins of
 *            port B (PCINT0) and port D (INT0..3).  --encoder-stress HZ instead runs all
 *            six at HZ edges/s continuously (phases staggered): the tick-budget case.
 *   limits   a switch closes (pin low: active low) within 0.05 rad of a hard stop.
 *   cells    ADC0..5 read the amplifier's zero (mid-scale) plus +-1 count of noise
 *            from --seed; an object between the jaws squeezes Ly/Ry (equal and opposite)
 *            once the gripper closes past 0.2 rad, up to the ADC's rails.  No other
 *            contacts: scenes run through the native build against the Python plant,
 *            which is the one physics.
 * Measurements (printed at exit, and written as JSON to --stats FILE):
 *   the firmware writes GPIOR0 = 1 at the start of each period tick (hal_sense) and 2 at
 *   its end (hal_tick_end); the harness takes avr->cycle at both (tick cycles, which
 *   include every interrupt taken meanwhile) and counts the cycles the CPU slept between
 *   two tick starts (busy = period - slept: all the work of one period, ISRs included),
 *   and the UART bytes each way per period.
 *
 * Pacing: the firmware sleeps (SLEEP_MODE_IDLE) when idle; the sleep callback waits for
 * the wall clock to catch up with simulated time (and wakes early for pty input), so the
 * emulated board runs in real time as long as simavr is faster than the AVR.  The lag
 * behind real time is measured and reported.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <libgen.h>
#include <limits.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_extint.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_interrupts.h"
#include "sim_io.h"
#include "sim_irq.h"
#include "sim_time.h"

/* ---- the board, as firmware/avr/pins.h wires it (data-space addresses, ATmega2560) ---- */
#define N_MOTORS 6
#define N_CELLS 6
#define REG_PORTA 0x22u  /* direction bits PA0..PA5 */
#define REG_GPIOR0 0x3Eu /* tick markers */
#define REG_TCCR3A 0x90u
#define REG_ICR3 0x96u
#define REG_TCCR4A 0xA0u
#define REG_ICR4 0xA6u
#define REG_UCSR0A 0xC0u
#define REG_UBRR0 0xC4u
#define MARK_START 1u
#define MARK_END 2u
static const uint16_t pwm_ocr[N_MOTORS] = {0x98, 0x9A, 0x9C, 0xA8, 0xAA, 0xAC}; /* OCR3A..C, OCR4A..C */
static const uint8_t pwm_com_bit[N_MOTORS] = {7, 5, 3, 7, 5, 3};                  /* COMnx1 in TCCRnA */
/* Encoder A/B: motors 0..3 on PB(2i), PB(2i+1); motor 4 on PD0/PD1, motor 5 on PD2/PD3. */
static const char enc_port[N_MOTORS] = {'B', 'B', 'B', 'B', 'D', 'D'};
static const uint8_t enc_bit_a[N_MOTORS] = {0, 2, 4, 6, 0, 2};
/* Limits: motors 0..3 on PC(2i) lower, PC(2i+1) upper; motors 4..5 on PL0..PL3. */
static const char lim_port[N_MOTORS] = {'C', 'C', 'C', 'C', 'L', 'L'};
static const uint8_t lim_bit_lo[N_MOTORS] = {0, 2, 4, 6, 0, 2};

/* ---- the model ---------------------------------------------------------------------- */
#define SUPPLY_V 12.0              /* pins.h SUPPLY_MV */
#define MOTOR_GAIN_RAD_V_S 0.1     /* joint speed per volt, DESIGN.md 1 (thesis eq. 4-4) */
#define MOTOR_TAU_S 0.1            /* mechanical time constant, DESIGN.md 1 */
#define LIMIT_MARGIN_RAD 0.05      /* virtual_rhino LIMIT_SWITCH_MARGIN_RAD */
#define MODEL_STEP_US 100u         /* model and pty service period, simulated time */
#define ENC_MAX_EDGE_HZ 20000.0    /* fastest pump: one edge per 50 us (a real XR-1 joint: < 1 kHz) */
#define CELL_ZERO_MV 2503u         /* reads 512 = the firmware's zero (simavr: mv * 1023 / 5000) */
#define CELL_NOISE_MV 5u           /* +-1 count */
/* An object between the jaws: the gripper (motor 5, positive closes) touches it at
 * GRIP_CONTACT_RAD and squeezes it like a spring; the jaws' y channels (Ly = ADC2, Ry = ADC5)
 * read the squeeze equal and opposite (DESIGN.md 1).  Assumed numbers, chosen so that the
 * 2000 g channels saturate 0.41 rad past contact: it exercises the ADC path to its rails. */
#define GRIP_CONTACT_RAD 0.2
#define GRIP_G_PER_RAD 5000.0
#define CELL_Y_COUNTS_PER_G 0.25   /* firmware/avr/board.c, Ly and Ry */
#define ADC_MV_PER_COUNT (5000.0 / 1023.0) /* simavr: counts = mv * 1023 / AVCC */
typedef struct {
    const char *name;
    double counts_per_rad; /* firmware/avr/board.c, INFO */
    double lo_rad, hi_rad; /* hard stops, virtual_rhino/physics/constants.py */
} joint_t;
static const joint_t joints[N_MOTORS] = {
    {"elbow", 500.4, -0.30, 3.05},   {"shoulder", 500.4, -0.60, 1.90}, {"waist", 416.67, -2.60, 2.60},
    {"wrist", 724.6, -1.60, 1.60},   {"wristrot", 229.183, -3.10, 3.10}, {"gripper", 500.4, -10.0, 10.0},
};
static const uint8_t gray[4] = {0u, 1u, 3u, 2u}; /* (B << 1) | A; A leads B counting up */

typedef struct {
    double angle_rad, speed_rad_s, volts;
    int64_t target;  /* counts the pins should show */
    int64_t emitted; /* counts the pins show */
    uint8_t limits;  /* bit 0 lower, bit 1 upper */
    int pump_running;
    int index;
} motor_t;

#define TICK_RING (1u << 16)
typedef struct {
    /* configuration */
    const char *firmware, *link, *stats_path, *scene;
    uint32_t seed;
    double stress_hz;
    int quiet, profile;
    /* simavr */
    avr_t *avr;
    avr_irq_t *uart_in;
    int xoff;
    /* pty */
    int master, slave;
    char slave_name[64];
    uint8_t in_buf[4096];
    size_t in_len, in_pos;
    uint8_t out_buf[65536];
    size_t out_len;
    uint64_t out_dropped;
    /* model */
    motor_t motor[N_MOTORS];
    avr_irq_t *enc_irq_a[N_MOTORS], *enc_irq_b[N_MOTORS];
    avr_irq_t *lim_irq[N_MOTORS][2];
    avr_irq_t *adc_irq[N_CELLS];
    uint32_t rng;
    /* pacing */
    struct timespec t0;
    int64_t lag_max_ns;
    /* measurements */
    uint64_t slept_cycles;
    uint64_t tick_start_cycle, last_start_cycle, slept_at_last_start;
    uint64_t tx_bytes, rx_bytes, tx_at_last_start, rx_at_last_start;
    uint64_t ticks, enc_edges;
    uint32_t tick_cycles[TICK_RING];
    uint32_t busy_cycles[TICK_RING];
    uint32_t period_cycles[TICK_RING];
    uint16_t tx_per_period[TICK_RING];
    uint16_t rx_per_period[TICK_RING];
    uint64_t n_rec;
} harness_t;

static harness_t H;
static volatile sig_atomic_t stop_requested;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static int64_t wall_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)(t.tv_sec - H.t0.tv_sec) * 1000000000LL + (t.tv_nsec - H.t0.tv_nsec);
}

static int64_t sim_ns(uint64_t cycle) { return (int64_t)((double)cycle * 1e9 / (double)H.avr->frequency); }

static uint32_t rng_next(void)
{
    H.rng = H.rng * 1664525u + 1013904223u; /* LCG, Numerical Recipes */
    return H.rng >> 8;
}

/* ---- pty ---------------------------------------------------------------------------- */
static int pty_open(void)
{
    H.master = posix_openpt(O_RDWR | O_NOCTTY);
    if (H.master < 0 || grantpt(H.master) != 0 || unlockpt(H.master) != 0) {
        perror("rhino-simavr: posix_openpt");
        return -1;
    }
    const char *name = ptsname(H.master);
    if (!name) {
        perror("rhino-simavr: ptsname");
        return -1;
    }
    snprintf(H.slave_name, sizeof H.slave_name, "%s", name);
    /* Keep a slave fd open ourselves: the master reads EIO once the last slave closes. */
    H.slave = open(H.slave_name, O_RDWR | O_NOCTTY);
    if (H.slave < 0) {
        perror("rhino-simavr: open slave");
        return -1;
    }
    struct termios tio;
    if (tcgetattr(H.slave, &tio) == 0) {
        cfmakeraw(&tio);
        tcsetattr(H.slave, TCSANOW, &tio);
    }
    int fl = fcntl(H.master, F_GETFL);
    fcntl(H.master, F_SETFL, fl | O_NONBLOCK);
    if (H.link) {
        unlink(H.link);
        if (symlink(H.slave_name, H.link) != 0) {
            fprintf(stderr, "rhino-simavr: cannot link %s -> %s: %s\n", H.link, H.slave_name, strerror(errno));
            return -1;
        }
    }
    return 0;
}

static void pty_flush(void)
{
    size_t done = 0;
    while (done < H.out_len) {
        ssize_t n = write(H.master, H.out_buf + done, H.out_len - done);
        if (n <= 0)
            break;
        done += (size_t)n;
    }
    if (done && done < H.out_len)
        memmove(H.out_buf, H.out_buf + done, H.out_len - done);
    H.out_len -= done;
}

static void pty_service(void)
{
    pty_flush();
    if (H.in_pos == H.in_len) {
        H.in_pos = H.in_len = 0;
        ssize_t n = read(H.master, H.in_buf, sizeof H.in_buf);
        if (n > 0)
            H.in_len = (size_t)n;
    }
    while (!H.xoff && H.in_pos < H.in_len) {
        avr_raise_irq(H.uart_in, H.in_buf[H.in_pos++]);
        H.rx_bytes++;
    }
}

static void uart_out_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    H.tx_bytes++;
    if (H.out_len == sizeof H.out_buf) {
        H.out_dropped++; /* the host does not read: like a board whose USB host went away */
        return;
    }
    H.out_buf[H.out_len++] = (uint8_t)value;
}

static void uart_xon_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (value)
        H.xoff = 0;
}

static void uart_xoff_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (value)
        H.xoff = 1;
}

/* ---- pacing: the sleep callback ------------------------------------------------------ */
static void sim_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    H.slept_cycles += how_long + 1u; /* simavr then advances cycle by 1 + how_long */
    int64_t ahead = sim_ns(avr->cycle + how_long) - wall_ns();
    if (ahead < -H.lag_max_ns)
        H.lag_max_ns = -ahead;
    if (ahead > 30000) {
        struct pollfd p = {.fd = H.master, .events = POLLIN};
        struct timespec to = {.tv_sec = ahead / 1000000000LL, .tv_nsec = ahead % 1000000000LL};
        if (ppoll(&p, 1, &to, NULL) > 0)
            pty_service();
    }
}

/* ---- encoders, limits, cells ------------------------------------------------------------ */
static void enc_set_pins(int i, int64_t count)
{
    uint8_t ab = gray[(uint8_t)(count & 3)];
    avr_raise_irq(H.enc_irq_a[i], ab & 1u);
    avr_raise_irq(H.enc_irq_b[i], (ab >> 1) & 1u);
}

static avr_cycle_count_t enc_pump(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    motor_t *m = (motor_t *)param;
    int i = m->index;
    if (H.stress_hz > 0) {
        m->emitted++;
    } else if (m->emitted < m->target) {
        m->emitted++;
    } else if (m->emitted > m->target) {
        m->emitted--;
    } else {
        m->pump_running = 0;
        return 0;
    }
    enc_set_pins(i, m->emitted);
    H.enc_edges++;
    double hz = H.stress_hz > 0 ? H.stress_hz : ENC_MAX_EDGE_HZ;
    avr_cycle_count_t period = (avr_cycle_count_t)((double)avr->frequency / hz);
    if (period < 1)
        period = 1;
    return when + period;
}

static void enc_start_pump(motor_t *m, avr_cycle_count_t delay)
{
    if (m->pump_running)
        return;
    m->pump_running = 1;
    avr_cycle_timer_register(H.avr, delay, enc_pump, m);
}

static uint16_t rd16(uint16_t addr) { return (uint16_t)(H.avr->data[addr] | (H.avr->data[addr + 1u] << 8)); }

static void model_step(double dt_s)
{
    uint8_t porta = H.avr->data[REG_PORTA];
    double a = exp(-dt_s / MOTOR_TAU_S);
    for (int i = 0; i < N_MOTORS; i++) {
        motor_t *m = &H.motor[i];
        const joint_t *j = &joints[i];
        uint8_t tccra = H.avr->data[i < 3 ? REG_TCCR3A : REG_TCCR4A];
        uint16_t top = rd16(i < 3 ? REG_ICR3 : REG_ICR4);
        uint16_t ocr = rd16(pwm_ocr[i]);
        double duty = (top && (tccra & (1u << pwm_com_bit[i]))) ? (double)ocr / (double)top : 0.0;
        if (duty > 1.0)
            duty = 1.0;
        m->volts = ((porta >> i) & 1u) ? duty * SUPPLY_V : -duty * SUPPLY_V;
        /* exact zero-order-hold step of speed' = (K V - speed) / tau */
        double target_speed = MOTOR_GAIN_RAD_V_S * m->volts;
        double s0 = m->speed_rad_s;
        double s1 = target_speed + (s0 - target_speed) * a;
        m->angle_rad += target_speed * dt_s + (s0 - target_speed) * MOTOR_TAU_S * (1.0 - a);
        m->speed_rad_s = s1;
        if (m->angle_rad <= j->lo_rad) {
            m->angle_rad = j->lo_rad;
            m->speed_rad_s = 0.0;
        } else if (m->angle_rad >= j->hi_rad) {
            m->angle_rad = j->hi_rad;
            m->speed_rad_s = 0.0;
        }
        uint8_t lim = (uint8_t)((m->angle_rad <= j->lo_rad + LIMIT_MARGIN_RAD ? 1u : 0u) |
                                (m->angle_rad >= j->hi_rad - LIMIT_MARGIN_RAD ? 2u : 0u));
        if (lim != m->limits) {
            m->limits = lim;
            avr_raise_irq(H.lim_irq[i][0], (lim & 1u) ? 0u : 1u); /* active low */
            avr_raise_irq(H.lim_irq[i][1], (lim & 2u) ? 0u : 1u);
        }
        if (H.stress_hz <= 0) {
            m->target = llround(m->angle_rad * j->counts_per_rad);
            if (m->target != m->emitted)
                enc_start_pump(m, 1);
        }
    }
    double squeeze_g = H.motor[5].angle_rad > GRIP_CONTACT_RAD
                           ? (H.motor[5].angle_rad - GRIP_CONTACT_RAD) * GRIP_G_PER_RAD : 0.0;
    double squeeze_mv = squeeze_g * CELL_Y_COUNTS_PER_G * ADC_MV_PER_COUNT;
    for (int c = 0; c < N_CELLS; c++) {
        int32_t noise = (int32_t)(rng_next() % (2u * CELL_NOISE_MV + 1u)) - (int32_t)CELL_NOISE_MV;
        double mv = (double)CELL_ZERO_MV + noise + (c == 2 ? squeeze_mv : c == 5 ? -squeeze_mv : 0.0);
        if (mv < 0.0)
            mv = 0.0;
        if (mv > 5000.0)
            mv = 5000.0; /* the amplifier's output swings to its rails */
        avr_raise_irq(H.adc_irq[c], (uint32_t)lround(mv));
    }
}

static avr_cycle_count_t periodic(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    int64_t lag = wall_ns() - sim_ns(avr->cycle);
    if (lag > H.lag_max_ns)
        H.lag_max_ns = lag;
    pty_service();
    model_step(MODEL_STEP_US * 1e-6);
    return when + avr_usec_to_cycles(avr, MODEL_STEP_US);
}

/* ---- tick markers ---------------------------------------------------------------------- */
static void gpior0_write(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)param;
    avr->data[addr] = v;
    if (v == MARK_START) {
        uint64_t now = avr->cycle;
        if (H.last_start_cycle) {
            uint64_t period = now - H.last_start_cycle;
            uint64_t slept = H.slept_cycles - H.slept_at_last_start;
            uint32_t k = (uint32_t)(H.n_rec % TICK_RING);
            H.period_cycles[k] = (uint32_t)period;
            H.busy_cycles[k] = (uint32_t)(period > slept ? period - slept : 0u);
            H.tx_per_period[k] = (uint16_t)(H.tx_bytes - H.tx_at_last_start);
            H.rx_per_period[k] = (uint16_t)(H.rx_bytes - H.rx_at_last_start);
        }
        H.last_start_cycle = now;
        H.slept_at_last_start = H.slept_cycles;
        H.tx_at_last_start = H.tx_bytes;
        H.rx_at_last_start = H.rx_bytes;
        H.tick_start_cycle = now;
    } else if (v == MARK_END && H.tick_start_cycle) {
        uint32_t k = (uint32_t)(H.n_rec % TICK_RING);
        H.tick_cycles[k] = (uint32_t)(avr->cycle - H.tick_start_cycle);
        H.tick_start_cycle = 0;
        H.ticks++;
        if (H.last_start_cycle && H.period_cycles[k])
            H.n_rec++;
    }
}

/* ---- --profile: where the CPU spends its awake cycles, by firmware symbol ----------------- */
#define PROFILE_EVERY_CYCLES 37u /* prime: does not lock onto a loop */
static avr_symbol_t **prof_sym;
static uint32_t prof_nsym;
static uint64_t *prof_hits;
static uint64_t prof_sleep_hits;
static uint64_t prof_vectors[64];

static void vector_running_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    if (value)
        prof_vectors[(uintptr_t)param & 63u]++;
}

static int cmp_sym(const void *a, const void *b)
{
    uint32_t x = (*(avr_symbol_t *const *)a)->addr, y = (*(avr_symbol_t *const *)b)->addr;
    return (x > y) - (x < y);
}

static avr_cycle_count_t profile_sample(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    if (avr->state == cpu_Sleeping) {
        prof_sleep_hits++;
    } else {
        uint32_t pc = avr->pc, lo = 0, hi = prof_nsym;
        while (hi - lo > 1) {
            uint32_t mid = (lo + hi) / 2;
            if (prof_sym[mid]->addr <= pc)
                lo = mid;
            else
                hi = mid;
        }
        if (prof_nsym)
            prof_hits[lo]++;
    }
    return when + PROFILE_EVERY_CYCLES;
}

static void profile_init(elf_firmware_t *fw)
{
    prof_sym = calloc(fw->symbolcount + 1u, sizeof *prof_sym);
    for (uint32_t i = 0; i < (uint32_t)fw->symbolcount; i++)
        if (fw->symbol[i]->addr < fw->flashsize && fw->symbol[i]->symbol[0] != '.')
            prof_sym[prof_nsym++] = fw->symbol[i];
    qsort(prof_sym, prof_nsym, sizeof *prof_sym, cmp_sym);
    prof_hits = calloc(prof_nsym + 1u, sizeof *prof_hits);
    avr_cycle_timer_register(H.avr, PROFILE_EVERY_CYCLES, profile_sample, NULL);
    for (uintptr_t v = 1; v < 57; v++) {
        avr_irq_t *irq = avr_get_interrupt_irq(H.avr, (uint8_t)v);
        if (irq)
            avr_irq_register_notify(irq + AVR_INT_IRQ_RUNNING, vector_running_hook, (void *)v);
    }
}

static void profile_report(void)
{
    if (!prof_hits)
        return;
    uint64_t awake = 0;
    for (uint32_t i = 0; i < prof_nsym; i++)
        awake += prof_hits[i];
    fprintf(stderr, "rhino-simavr: profile: %.1f %% asleep; awake time by function:\n",
            100.0 * prof_sleep_hits / (double)(prof_sleep_hits + awake + 1u));
    double sim_s = (double)H.avr->cycle / (double)H.avr->frequency;
    fprintf(stderr, "rhino-simavr: profile: interrupts per second by vector:");
    for (int v = 0; v < 64; v++)
        if (prof_vectors[v])
            fprintf(stderr, " %d:%.0f", v, (double)prof_vectors[v] / sim_s);
    fprintf(stderr, "\n");
    for (int k = 0; k < 20; k++) {
        uint32_t best = 0;
        for (uint32_t i = 1; i < prof_nsym; i++)
            if (prof_hits[i] > prof_hits[best])
                best = i;
        if (!prof_hits[best])
            break;
        fprintf(stderr, "  %5.1f %%  %s\n", 100.0 * prof_hits[best] / (double)awake, prof_sym[best]->symbol);
        prof_hits[best] = 0;
    }
}

/* ---- statistics ----------------------------------------------------------------------------- */
static int cmp_u32(const void *a, const void *b)
{
    uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
    return (x > y) - (x < y);
}

typedef struct {
    uint32_t median, p99, max;
} dist_t;

static dist_t dist_of(const uint32_t *src, uint32_t n, uint32_t *scratch)
{
    dist_t d = {0, 0, 0};
    if (!n)
        return d;
    memcpy(scratch, src, n * sizeof *scratch);
    qsort(scratch, n, sizeof *scratch, cmp_u32);
    d.median = scratch[n / 2];
    d.p99 = scratch[(uint32_t)((n - 1) * 0.99)];
    d.max = scratch[n - 1];
    return d;
}

static void report(void)
{
    static uint32_t scratch[TICK_RING], tmp[TICK_RING];
    uint32_t n = (uint32_t)(H.n_rec < TICK_RING ? H.n_rec : TICK_RING);
    /* Only the periods at the most common (fastest configured) period count for the budget. */
    dist_t per = dist_of(H.period_cycles, n, scratch);
    uint32_t m = 0;
    static uint32_t t_sel[TICK_RING], b_sel[TICK_RING], tx_sel[TICK_RING], rx_sel[TICK_RING], ba_sel[TICK_RING];
    uint32_t ma = 0; /* periods in which bytes arrived (a command was received): the full cycle */
    for (uint32_t k = 0; k < n; k++) {
        uint32_t p = H.period_cycles[k];
        if (p * 10u >= per.median * 9u && p * 10u <= per.median * 11u) {
            t_sel[m] = H.tick_cycles[k];
            b_sel[m] = H.busy_cycles[k];
            tx_sel[m] = H.tx_per_period[k];
            rx_sel[m] = H.rx_per_period[k];
            m++;
            if (H.rx_per_period[k] > 0)
                ba_sel[ma++] = H.busy_cycles[k];
        }
    }
    dist_t tick = dist_of(t_sel, m, tmp);
    dist_t busy = dist_of(b_sel, m, tmp);
    dist_t tx = dist_of(tx_sel, m, tmp);
    dist_t rx = dist_of(rx_sel, m, tmp);
    dist_t busy_rx = dist_of(ba_sel, ma, tmp);
    uint16_t ubrr = rd16(REG_UBRR0);
    int u2x = (H.avr->data[REG_UCSR0A] >> 1) & 1;
    double baud = (double)H.avr->frequency / ((ubrr + 1.0) * (u2x ? 8.0 : 16.0));
    double period_us = per.median * 1e6 / (double)H.avr->frequency;
    double rate_hz = period_us > 0 ? 1e6 / period_us : 0;
    double wire_bytes = baud / 10.0 * period_us * 1e-6; /* 8N1: 10 bit times a byte */
    double sim_s = (double)H.avr->cycle / (double)H.avr->frequency;
    double wall_s = (double)wall_ns() * 1e-9;
    FILE *f = stderr;
    if (!H.quiet || H.stats_path) {
        fprintf(f, "rhino-simavr: %.3f s simulated in %.3f s wall, lag behind real time max %.3f ms\n", sim_s,
                wall_s, (double)H.lag_max_ns * 1e-6);
        fprintf(f, "rhino-simavr: %u periods of %u cycles (%.0f Hz); tick cycles median %u p99 %u max %u (%.1f %% of "
                   "the period); busy cycles per period median %u max %u (%.1f %%)\n",
                m, per.median, rate_hz, tick.median, tick.p99, tick.max,
                per.median ? 100.0 * tick.max / per.median : 0.0, busy.median, busy.max,
                per.median ? 100.0 * busy.max / per.median : 0.0);
        fprintf(f, "rhino-simavr: UART %.0f baud: tx bytes per period median %u max %u, rx median %u max %u, "
                   "wire capacity %.0f bytes per period; encoder edges %llu\n",
                baud, tx.median, tx.max, rx.median, rx.max, wire_bytes, (unsigned long long)H.enc_edges);
    }
    if (H.stats_path) {
        FILE *js = fopen(H.stats_path, "w");
        if (!js) {
            fprintf(stderr, "rhino-simavr: cannot write %s: %s\n", H.stats_path, strerror(errno));
            return;
        }
        fprintf(js,
                "{\n  \"f_cpu_hz\": %u,\n  \"baud\": %.0f,\n  \"sim_s\": %.6f,\n  \"wall_s\": %.6f,\n"
                "  \"lag_max_ms\": %.3f,\n  \"periods\": %u,\n  \"period_cycles\": %u,\n  \"rate_hz\": %.1f,\n"
                "  \"tick_cycles_median\": %u,\n  \"tick_cycles_p99\": %u,\n  \"tick_cycles_max\": %u,\n"
                "  \"busy_cycles_median\": %u,\n  \"busy_cycles_p99\": %u,\n  \"busy_cycles_max\": %u,\n"
                "  \"answered_periods\": %u,\n  \"busy_answered_median\": %u,\n  \"busy_answered_max\": %u,\n"
                "  \"tx_bytes_per_period_median\": %u,\n  \"tx_bytes_per_period_max\": %u,\n"
                "  \"rx_bytes_per_period_median\": %u,\n  \"rx_bytes_per_period_max\": %u,\n"
                "  \"wire_bytes_per_period\": %.1f,\n  \"encoder_edges\": %llu,\n  \"encoder_stress_hz\": %.1f,\n"
                "  \"tx_bytes\": %llu,\n  \"rx_bytes\": %llu,\n  \"ticks\": %llu\n}\n",
                H.avr->frequency, baud, sim_s, wall_s, (double)H.lag_max_ns * 1e-6, m, per.median, rate_hz,
                tick.median, tick.p99, tick.max, busy.median, busy.p99, busy.max, ma, busy_rx.median, busy_rx.max, tx.median, tx.max, rx.median, rx.max,
                wire_bytes, (unsigned long long)H.enc_edges, H.stress_hz, (unsigned long long)H.tx_bytes,
                (unsigned long long)H.rx_bytes, (unsigned long long)H.ticks);
        fclose(js);
    }
}

/* ---- set-up ------------------------------------------------------------------------------------ */
static const char *default_firmware(void)
{
    static char path[PATH_MAX];
    char exe[PATH_MAX];
    ssize_t n = readlink("/proc/self/exe", exe, sizeof exe - 1);
    if (n <= 0)
        return "firmware/build/avr/rhino-fw.elf";
    exe[n] = '\0';
    snprintf(path, sizeof path, "%s/../avr/rhino-fw.elf", dirname(exe));
    return path;
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: rhino-simavr [--firmware ELF] [--link PATH] [--scene NAME] [--seed N] [--lockstep]\n"
            "                    [--rate HZ] [--stats FILE] [--encoder-stress HZ] [--quiet] [--profile]\n"
            "Runs the AVR board firmware in simavr with USART0 on a pty; prints 'PTY /dev/pts/N' first.\n"
            "  --firmware ELF        the .elf to run (default: ../avr/rhino-fw.elf next to this binary)\n"
            "  --link PATH           also make PATH a symlink to the pty\n"
            "  --scene NAME          accepted for spawn: compatibility; the motor model has no contacts\n"
            "  --seed N              seed of the load-cell noise (default 1)\n"
            "  --lockstep            accepted, no effect: a board runs in real time (INFO flags bit 0 = 0)\n"
            "  --rate HZ             accepted and ignored: the firmware's INFO lists its rates\n"
            "  --record FILE, --watchdog-ms MS   accepted and ignored (virtual-rhino options)\n"
            "  --stats FILE          write the cycle and UART measurements as JSON at exit\n"
            "  --encoder-stress HZ   run all six encoders at HZ edges/s (tick budget), ignoring the model\n"
            "  --profile             sample the program counter; print awake time by function at exit\n");
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"firmware", required_argument, 0, 'f'}, {"link", required_argument, 0, 'l'},
        {"scene", required_argument, 0, 's'},    {"seed", required_argument, 0, 'S'},
        {"lockstep", no_argument, 0, 'L'},       {"rate", required_argument, 0, 'r'},
        {"stats", required_argument, 0, 'j'},    {"encoder-stress", required_argument, 0, 'e'},
        {"quiet", no_argument, 0, 'q'},          {"help", no_argument, 0, 'h'},
        {"profile", no_argument, 0, 'p'},        {"record", required_argument, 0, 'R'},
        {"watchdog-ms", required_argument, 0, 'W'},
        {0, 0, 0, 0},
    };
    H.seed = 1;
    H.scene = "free";
    int c;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'f': H.firmware = optarg; break;
        case 'l': H.link = optarg; break;
        case 's': H.scene = optarg; break;
        case 'S': H.seed = (uint32_t)strtoul(optarg, NULL, 0); break;
        case 'L':
            fprintf(stderr, "rhino-simavr: --lockstep ignored: the AVR board runs in real time (INFO flags bit 0 "
                            "= 0; SPEC 5.5 is for virtual devices); spawn:?device=firmware&lockstep=1 is the "
                            "reproducible run\n");
            break;
        case 'r': break;
        case 'R':
            fprintf(stderr, "rhino-simavr: --record ignored: the board records nothing (use device=firmware)\n");
            break;
        case 'W':
            fprintf(stderr, "rhino-simavr: --watchdog-ms ignored: the .elf's INFO default is fixed; CONFIGURE sets "
                            "the watchdog\n");
            break;
        case 'j': H.stats_path = optarg; break;
        case 'e': H.stress_hz = strtod(optarg, NULL); break;
        case 'q': H.quiet = 1; break;
        case 'p': H.profile = 1; break;
        case 'h': usage(stdout); return 0;
        default: usage(stderr); return 2;
        }
    }
    if (optind < argc) {
        usage(stderr);
        return 2;
    }
    if (!H.firmware)
        H.firmware = default_firmware();
    H.rng = H.seed * 2654435761u + 1u;

    /* libsimavr prints "Loaded ..." to stdout while loading: send that to stderr, so that the
     * PTY line stays the first line of stdout. */
    fflush(stdout);
    int saved_stdout = dup(STDOUT_FILENO);
    dup2(STDERR_FILENO, STDOUT_FILENO);
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    int elf_rc = elf_read_firmware(H.firmware, &fw);
    fflush(stdout);
    dup2(saved_stdout, STDOUT_FILENO);
    close(saved_stdout);
    if (elf_rc != 0) {
        fprintf(stderr, "rhino-simavr: cannot read firmware %s (build it: make -C firmware/avr)\n", H.firmware);
        return 1;
    }
    if (strcmp(fw.mmcu, "atmega2560") != 0 || fw.frequency == 0) {
        fprintf(stderr, "rhino-simavr: %s names mcu '%s' at %u Hz; expected atmega2560 (AVR_MCU section)\n",
                H.firmware, fw.mmcu, fw.frequency);
        return 1;
    }
    H.avr = avr_make_mcu_by_name(fw.mmcu);
    if (!H.avr) {
        fprintf(stderr, "rhino-simavr: simavr has no core %s\n", fw.mmcu);
        return 1;
    }
    avr_init(H.avr);
    H.avr->log = 1; /* LOG_ERROR */
    fflush(stdout);
    saved_stdout = dup(STDOUT_FILENO);
    dup2(STDERR_FILENO, STDOUT_FILENO);
    avr_load_firmware(H.avr, &fw);
    fflush(stdout);
    dup2(saved_stdout, STDOUT_FILENO);
    close(saved_stdout);
    if (!H.avr->avcc)
        H.avr->vcc = H.avr->avcc = H.avr->aref = 5000;
    H.avr->sleep = sim_sleep;

    if (pty_open() != 0)
        return 1;

    /* USART0 <-> pty */
    H.xoff = 1; /* until the firmware enables its receiver */
    H.uart_in = avr_io_getirq(H.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(H.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), uart_out_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(H.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), uart_xon_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(H.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), uart_xoff_hook,
                            NULL);
    uint32_t uart_flags = 0;
    avr_ioctl(H.avr, AVR_IOCTL_UART_GET_FLAGS('0'), &uart_flags);
    uart_flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(H.avr, AVR_IOCTL_UART_SET_FLAGS('0'), &uart_flags);

    /* pins.  INT0..3 (encoders 4, 5) start in low-level mode (EICRA = 0) until the firmware
     * selects any-edge, and INT4..7 stay there (PE4, PE5 are PWM outputs, interrupts masked):
     * simavr's strict level emulation would poll every low pin every cycle. */
    for (uint8_t e = 0; e < 8; e++)
        avr_extint_set_strict_lvl_trig(H.avr, e, 0);
    for (int i = 0; i < N_MOTORS; i++) {
        H.motor[i].index = i;
        H.enc_irq_a[i] = avr_io_getirq(H.avr, AVR_IOCTL_IOPORT_GETIRQ(enc_port[i]), enc_bit_a[i]);
        H.enc_irq_b[i] = avr_io_getirq(H.avr, AVR_IOCTL_IOPORT_GETIRQ(enc_port[i]), enc_bit_a[i] + 1);
        H.lim_irq[i][0] = avr_io_getirq(H.avr, AVR_IOCTL_IOPORT_GETIRQ(lim_port[i]), lim_bit_lo[i]);
        H.lim_irq[i][1] = avr_io_getirq(H.avr, AVR_IOCTL_IOPORT_GETIRQ(lim_port[i]), lim_bit_lo[i] + 1);
        enc_set_pins(i, 0);
        avr_raise_irq(H.lim_irq[i][0], 1); /* open switch: the pull-up reads high */
        avr_raise_irq(H.lim_irq[i][1], 1);
    }
    for (int ch = 0; ch < N_CELLS; ch++)
        H.adc_irq[ch] = avr_io_getirq(H.avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + ch);
    avr_register_io_write(H.avr, REG_GPIOR0, gpior0_write, NULL);
    avr_cycle_timer_register_usec(H.avr, MODEL_STEP_US, periodic, NULL);
    if (H.stress_hz > 0) {
        for (int i = 0; i < N_MOTORS; i++) /* staggered phases: six encoders, six interrupt moments */
            enc_start_pump(&H.motor[i], 1 + (avr_cycle_count_t)((double)H.avr->frequency / H.stress_hz * i / N_MOTORS));
    }
    if (H.profile)
        profile_init(&fw);
    if (strcmp(H.scene, "free") != 0 && !H.quiet)
        fprintf(stderr, "rhino-simavr: scene '%s': the harness's motor model has no contacts (free motion)\n",
                H.scene);

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    printf("PTY %s\n", H.slave_name);
    fflush(stdout);
    clock_gettime(CLOCK_MONOTONIC, &H.t0);

    int state = cpu_Running;
    while (!stop_requested) {
        state = avr_run(H.avr);
        if (state == cpu_Done || state == cpu_Crashed)
            break;
    }
    report();
    profile_report();
    if (H.link)
        unlink(H.link);
    if (state == cpu_Crashed) {
        fprintf(stderr, "rhino-simavr: the firmware crashed at pc 0x%x\n", H.avr->pc);
        return 1;
    }
    return 0;
}
