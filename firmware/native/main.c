/*
 * main.c - the firmware core as a Linux program serving a pty like `virtual-rhino`.
 *
 *   rhino-fw [--link PATH] [--scene NAME|FILE] [--seed N] [--lockstep] [--rate HZ]
 *            [--watchdog-ms MS] [--record FILE] [--python EXE]
 *
 * The first stdout line is `PTY /dev/pts/N`; diagnostics go to stderr; SIGINT
 * and SIGTERM end it with exit code 0 after removing the --link symlink.  The
 * HAL (this file) is coupled to the Python physics through a child process
 * (plant_link.h says why): hal_sense() and hal_motors_set() step the Plant.
 *
 * Real time: ticks on absolute CLOCK_MONOTONIC deadlines (a timerfd armed with
 * TFD_TIMER_ABSTIME at the core's next deadline, k * period after boot, so the
 * schedule never drifts however late a wake-up is).  Lockstep (SPEC 5.5): the
 * core advances one period per answered TELEMETRY; the clock only drives the
 * 200 ms re-send and the 1 s pause.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/timerfd.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "../core/codec.h"
#include "../core/core.h"
#include "../core/hal.h"
#include "plant_link.h"

static const uint16_t RATES_HZ[] = {100, 200, 250, 500, 1000}; /* as virtual_rhino.model.RATES_HZ */
#define DEFAULT_WATCHDOG_MS 50u                                /* as virtual_rhino.model */
#define VOLTAGE_LIMIT_MV 12000u                                /* the motors' drive saturation, 12 V */

static hal_board_t board;
static int master_fd = -1, slave_fd = -1, to_plant = -1, from_plant = -1, wake_r = -1, wake_w = -1;
static pid_t plant_pid = -1;
static volatile sig_atomic_t stop_requested = 0;
static char pty_path[128], link_path[4096];
static FILE *record_fp;
static uint64_t bytes_lost, record_dev64;
static uint32_t record_last_t;
static int16_t held_mv[CFG_MAX_MOTORS];
static uint32_t plant_t;   /* device time the plant has been integrated to */
static double tool_force[3];
static uint8_t plant_started, have_sample, booted;
static uint32_t boot_now;  /* the clock value of the first core_run(): device time 0 in real time */
static uint8_t last_sample[PL_SAMPLE_BYTES];
static uint64_t samples_skipped;

/* ---- process plumbing ----------------------------------------------------------- */
static void die(const char *what) {
    fprintf(stderr, "rhino-fw: error: %s\n", what);
    exit(1);
}

static int write_all(int fd, const uint8_t *p, size_t n) {
    while (n) {
        ssize_t k = write(fd, p, n);
        if (k < 0) {
            if (errno == EINTR) continue;
            return -1;
        }
        p += k;
        n -= (size_t)k;
    }
    return 0;
}

static int read_all(int fd, uint8_t *p, size_t n) {
    while (n) {
        ssize_t k = read(fd, p, n);
        if (k < 0) {
            if (errno == EINTR) continue;
            return -1;
        }
        if (k == 0) return -1;
        p += k;
        n -= (size_t)k;
    }
    return 0;
}

static void on_signal(int sig) {
    int saved = errno;
    (void)sig;
    stop_requested = 1;
    if (wake_w >= 0) {
        ssize_t r = write(wake_w, "x", 1);
        (void)r;
    }
    errno = saved;
}

static uint64_t mono_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ull + (uint64_t)ts.tv_nsec;
}

/* ---- the plant child ----------------------------------------------------------------- */
static void start_plant(const char *python, const char *scene, const char *seed) {
    int in_pipe[2], out_pipe[2];
    uint8_t d[PL_DESC_BYTES];
    uint8_t i;
    if (pipe(in_pipe) < 0 || pipe(out_pipe) < 0) die("cannot create the plant pipes");
    plant_pid = fork();
    if (plant_pid < 0) die("cannot fork the plant process");
    if (plant_pid == 0) {
        prctl(PR_SET_PDEATHSIG, SIGTERM);
        signal(SIGINT, SIG_IGN); /* the firmware ends the child by closing its stdin */
        dup2(in_pipe[0], 0);
        dup2(out_pipe[1], 1);
        close(in_pipe[0]); close(in_pipe[1]); close(out_pipe[0]); close(out_pipe[1]);
        execlp(python, python, "-m", "virtual_rhino.plant_link", "--scene", scene, "--seed", seed, (char *)NULL);
        fprintf(stderr, "rhino-fw: error: cannot run %s: %s\n", python, strerror(errno));
        _exit(127);
    }
    close(in_pipe[0]);
    close(out_pipe[1]);
    to_plant = in_pipe[1];
    from_plant = out_pipe[0];
    fcntl(to_plant, F_SETFD, FD_CLOEXEC);
    fcntl(from_plant, F_SETFD, FD_CLOEXEC);
    if (read_all(from_plant, d, sizeof d) < 0 || memcmp(d, "RHPL", 4) != 0)
        die("the plant process (python -m virtual_rhino.plant_link) did not start; see its error above");
    board.n_motors = d[4];
    board.n_cells = d[5];
    if (board.n_motors < 1 || board.n_motors > CFG_MAX_MOTORS || board.n_cells > CFG_MAX_CELLS)
        die("the plant describes more motors or cells than the firmware supports");
    for (i = 0; i < PL_MAX_MOTORS; i++) {
        const uint8_t *p = d + 6 + 12 * i;
        if (i < board.n_motors) {
            memcpy(board.motors[i].name, p, 8);
            board.motors[i].counts_per_rad_milli = rh_get32(p + 8);
        }
    }
    for (i = 0; i < PL_MAX_CELLS; i++) {
        const uint8_t *p = d + 6 + 12 * PL_MAX_MOTORS + 12 * i;
        if (i < board.n_cells) {
            memcpy(board.cells[i].name, p, 6);
            board.cells[i].counts_per_gram_milli = rh_get32(p + 6);
            board.cells[i].range_g = rh_get16(p + 10);
        }
    }
    plant_started = 1;
}

static void plant_request(uint32_t op, uint32_t dt_us, const int16_t *mv) {
    uint8_t r[PL_REQ_BYTES];
    uint8_t i;
    memset(r, 0, sizeof r);
    rh_put32(r, op);
    rh_put32(r + 4, dt_us);
    for (i = 0; i < board.n_motors; i++) rh_put16(r + 8 + 2 * i, (uint16_t)mv[i]);
    if (write_all(to_plant, r, sizeof r) < 0) die("the plant process went away");
}

static void stop_plant(void) {
    int status;
    if (plant_pid <= 0) return;
    if (to_plant >= 0) close(to_plant); /* end of input: the child exits 0 */
    to_plant = -1;
    if (waitpid(plant_pid, &status, 0) < 0) kill(plant_pid, SIGKILL);
    plant_pid = -1;
}

/* ---- HAL ------------------------------------------------------------------------------ */
const hal_board_t *hal_board(void) { return &board; }

uint32_t hal_time_us(void) { return (uint32_t)(mono_ns() / 1000u); }

uint16_t hal_uart_read(uint8_t *dst, uint16_t max) {
    ssize_t n = read(master_fd, dst, max);
    return n > 0 ? (uint16_t)n : 0u;
}

uint16_t hal_uart_tx_free(void) { return 0xFFFFu; } /* a pty takes what it takes; the rest is lost (below) */

void hal_uart_write(const uint8_t *src, uint16_t n) {
    /* What the pty will not take is lost, as on a UART nobody listens to (virtual_rhino.server). */
    ssize_t k = write(master_fd, src, n);
    if (k < 0) k = 0;
    if ((uint16_t)k < n) bytes_lost += (uint16_t)(n - (uint16_t)k);
}

/*
 * The plant is driven ahead of the ticks where the volts of the rest of the period are known,
 * so that at a tick the sample is usually waiting in the pipe and the tick costs the firmware one
 * wake-up, as in the Python device, instead of a round trip through a second process (which a
 * loaded machine stretches to milliseconds).  Real time only; lockstep steps exactly at the ticks.
 *
 *   - after an applied command (hal_motors_set) and after a tick outside ENABLED (outputs zero until
 *     an ENABLE and a command), the HAL asks at once for "step to the next tick and sample";
 *   - hal_sense() then reads the replies still in the pipe and keeps the latest;
 *   - plant_t is where the plant will be once every request sent has been served.  An output
 *     change at a time the plant has already passed (a second change within one period: a STOP
 *     after a command, the first command after an ENABLE) reaches the physics at plant_t, at
 *     most one period late.  The firmware's own outputs (TELEMETRY applied_mv, --record) change
 *     at once either way; only the simulated motors lag, like a driver with that latency.
 *   - a tick that is not the last one due (the process woke late) only steps the plant.
 */
static uint32_t pending;    /* SAMPLE replies not read yet */
static uint32_t dev_now(void) { return (uint32_t)(hal_time_us() - boot_now); }

static void read_pending(void) {
    while (pending) {
        if (read_all(from_plant, last_sample, PL_SAMPLE_BYTES) < 0) die("the plant process went away");
        pending--;
        have_sample = 1;
    }
}

static void step_to(uint32_t t, uint32_t op) {
    int32_t dt = (int32_t)(t - plant_t);
    if (dt > 0 || op == PL_OP_SAMPLE) plant_request(op, dt > 0 ? (uint32_t)dt : 0u, held_mv);
    if (dt > 0) plant_t = t;
    if (op == PL_OP_SAMPLE) pending++;
}

static void prefetch_next_tick(void) {
    uint32_t next = core_next_tick_us();
    if (board.lockstep || !booted) return;
    if ((int32_t)(next - plant_t) <= 0) return;            /* already there */
    if ((int32_t)(dev_now() - next) >= 0) return;          /* already due: running late, no look-ahead */
    step_to(next, PL_OP_SAMPLE);
}

void hal_motors_set(const int16_t *mv, uint32_t dev_time_us) {
    uint8_t changed = memcmp(held_mv, mv, sizeof(int16_t) * board.n_motors) != 0;
    step_to(dev_time_us, PL_OP_STEP); /* integrate to the change with the old outputs (model.py _integrate_to) */
    memcpy(held_mv, mv, sizeof(int16_t) * board.n_motors);
    if (changed || (int32_t)(dev_time_us - core_device_time_us()) > 0) prefetch_next_tick();
}

/* Real time, running late: a tick that is not the last one due (its TELEMETRY will not be sent). */
static uint8_t catching_up(uint32_t dev_time_us) {
    if (board.lockstep || !have_sample || !booted) return 0;
    return (int32_t)(dev_now() - dev_time_us) >= (int32_t)core_period_us();
}

void hal_sense(uint32_t dev_time_us, hal_sense_t *out) {
    const uint8_t *s = last_sample;
    uint8_t i;
    if (catching_up(dev_time_us)) {
        step_to(dev_time_us, PL_OP_STEP);
        samples_skipped++;
    } else {
        if ((int32_t)(dev_time_us - plant_t) > 0 || !pending) step_to(dev_time_us, PL_OP_SAMPLE);
        read_pending(); /* the latest reply: the plant at this tick (or up to a period ahead, above) */
    }
    for (i = 0; i < board.n_motors; i++) out->encoder_counts[i] = (int32_t)rh_get32(s + 4 * i);
    for (i = 0; i < board.n_cells; i++) out->cell_raw[i] = (int16_t)rh_get16(s + 4 * PL_MAX_MOTORS + 2 * i);
    out->limits = rh_get16(s + 4 * PL_MAX_MOTORS + 2 * PL_MAX_CELLS);
    out->cell_saturated = rh_get16(s + 4 * PL_MAX_MOTORS + 2 * PL_MAX_CELLS + 2);
    out->cell_fresh = (uint16_t)((1u << board.n_cells) - 1u); /* the plant samples every cell every step */
    for (i = 0; i < 3; i++) {
        uint64_t bits = (uint64_t)rh_get32(s + 52 + 8 * i) | ((uint64_t)rh_get32(s + 56 + 8 * i) << 32);
        memcpy(&tool_force[i], &bits, sizeof bits);
    }
}

void hal_tick_end(uint32_t dev_time_us, uint8_t state, uint8_t fault, const int16_t *applied_mv) {
    uint8_t i;
    if (state != CORE_ENABLED) prefetch_next_tick(); /* outputs zero until an ENABLE and a command */
    if (!record_fp) return;
    record_dev64 += (uint32_t)(dev_time_us - record_last_t); /* unwrapped, as the Python record */
    record_last_t = dev_time_us;
    fprintf(record_fp, "%llu,%u,%u", (unsigned long long)record_dev64, state, fault);
    for (i = 0; i < board.n_motors; i++) fprintf(record_fp, ",%d", applied_mv[i]);
    fprintf(record_fp, ",%.6g,%.6g,%.6g\n", tool_force[0], tool_force[1], tool_force[2]);
}

/* ---- the pty ----------------------------------------------------------------------------- */
static void set_raw(int fd) {
    struct termios t;
    if (tcgetattr(fd, &t) < 0) die("cannot read the pty's terminal settings");
    cfmakeraw(&t);
    if (tcsetattr(fd, TCSANOW, &t) < 0) die("cannot put the pty in raw mode");
}

static void remove_link(void) {
    char cur[4096];
    ssize_t n;
    if (!link_path[0]) return;
    n = readlink(link_path, cur, sizeof cur - 1);
    if (n < 0) return;
    cur[n] = '\0';
    if (strcmp(cur, pty_path) == 0) unlink(link_path);
}

static void install_link(void) {
    struct stat st;
    char tmp[4200];
    if (lstat(link_path, &st) == 0) {
        char cur[4096];
        ssize_t n;
        struct stat target;
        if (!S_ISLNK(st.st_mode)) {
            fprintf(stderr, "rhino-fw: error: --link %s exists and is not a symlink; refusing to replace it\n",
                    link_path);
            exit(1);
        }
        n = readlink(link_path, cur, sizeof cur - 1);
        cur[n < 0 ? 0 : n] = '\0';
        if (strcmp(cur, pty_path) != 0 && !(strncmp(cur, "/dev/pts/", 9) == 0 && stat(cur, &target) != 0)) {
            fprintf(stderr, "rhino-fw: error: --link %s is a symlink to %s, not a stale pty link; refusing\n",
                    link_path, cur);
            exit(1);
        }
    }
    snprintf(tmp, sizeof tmp, "%s.%ld.tmp", link_path, (long)getpid());
    if (symlink(pty_path, tmp) < 0 || rename(tmp, link_path) < 0) {
        unlink(tmp);
        fprintf(stderr, "rhino-fw: error: cannot create --link %s: %s\n", link_path, strerror(errno));
        exit(1);
    }
}

static void open_pty(void) {
    const char *name;
    uint8_t zero = 0;
    if (openpty(&master_fd, &slave_fd, NULL, NULL, NULL) < 0) die("cannot open a pty");
    set_raw(master_fd);
    set_raw(slave_fd); /* both ends: a fresh pty is cooked (0x03 would be Ctrl-C) */
    fcntl(master_fd, F_SETFL, fcntl(master_fd, F_GETFL) | O_NONBLOCK);
    fcntl(master_fd, F_SETFD, FD_CLOEXEC);
    fcntl(slave_fd, F_SETFD, FD_CLOEXEC); /* kept open: reading the master never sees EIO */
    name = ttyname(slave_fd);
    if (!name) die("cannot name the pty");
    snprintf(pty_path, sizeof pty_path, "%s", name);
    if (link_path[0]) install_link();
    hal_uart_write(&zero, 1); /* SPEC 2.4: end whatever partial frame a reader may hold */
    printf("PTY %s\n", pty_path);
    fflush(stdout);
}

/* ---- options -------------------------------------------------------------------------------- */
static void usage(FILE *f) {
    fprintf(f,
            "usage: rhino-fw [--link PATH] [--scene NAME|FILE] [--seed N] [--lockstep] [--rate HZ]\n"
            "                [--watchdog-ms MS] [--record FILE] [--python EXE]\n"
            "The rhino-hil board firmware core (firmware/core) on a pty, its HAL coupled to the\n"
            "virtual Rhino's physics (python -m virtual_rhino.plant_link). Prints 'PTY /dev/pts/N' first.\n"
            "  --rate HZ        initial telemetry rate, one of 100 200 250 500 1000 (default 1000)\n"
            "  --watchdog-ms MS initial watchdog (default 50; CONFIGURE changes it)\n"
            "  --record FILE    CSV, one row per period: device_time_us, state, fault, applied_mv_<motor>...,\n"
            "                   tool_f_r_n, tool_f_z_n, tool_tau_psi_nm\n"
            "  --python EXE     interpreter for the plant (default $RHINO_FW_PYTHON or python3)\n");
}

static long parse_long(const char *opt, const char *v, long lo, long hi) {
    char *end;
    long x;
    errno = 0;
    x = strtol(v, &end, 10);
    if (errno || *end || end == v || x < lo || x > hi) {
        fprintf(stderr, "rhino-fw: error: %s needs an integer in [%ld, %ld], got '%s'\n", opt, lo, hi, v);
        exit(2);
    }
    return x;
}

int main(int argc, char **argv) {
    const char *scene = "free", *seed = "0", *record = NULL;
    const char *python = getenv("RHINO_FW_PYTHON");
    long seed_n = 0, rate = 1000, wd = DEFAULT_WATCHDOG_MS;
    int lockstep = 0, i, tfd, wake[2];
    struct sigaction sa;
    if (!python || !*python) python = "python3";
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(a, "--lockstep")) {
            lockstep = 1;
            continue;
        }
        if (!v) {
            fprintf(stderr, "rhino-fw: error: unknown option or missing value: %s\n", a);
            usage(stderr);
            return 2;
        }
        if (!strcmp(a, "--link")) snprintf(link_path, sizeof link_path, "%s", v);
        else if (!strcmp(a, "--scene")) scene = v;
        else if (!strcmp(a, "--seed")) { seed = v; seed_n = parse_long(a, v, -2147483647L, 2147483647L); }
        else if (!strcmp(a, "--rate")) rate = parse_long(a, v, 1, 65535);
        else if (!strcmp(a, "--watchdog-ms")) wd = parse_long(a, v, 1, 65535);
        else if (!strcmp(a, "--record")) record = v;
        else if (!strcmp(a, "--python")) python = v;
        else {
            fprintf(stderr, "rhino-fw: error: unknown option %s (the firmware has no --faults or --violate)\n", a);
            usage(stderr);
            return 2;
        }
        i++;
    }
    {
        size_t k;
        int ok = 0;
        for (k = 0; k < sizeof RATES_HZ / sizeof RATES_HZ[0]; k++) ok |= RATES_HZ[k] == rate;
        if (!ok) {
            fprintf(stderr, "rhino-fw: error: --rate %ld is not one of 100 200 250 500 1000\n", rate);
            return 2;
        }
    }
    board.device_kind = 1; /* virtual: the arm is simulated (SPEC 4.2) */
    board.lockstep = (uint8_t)lockstep;
    {
        char serial[16]; /* exactly 12 characters: no NUL in INFO (SPEC notation) */
        snprintf(serial, sizeof serial, "FW1-%08ld", ((seed_n % 100000000L) + 100000000L) % 100000000L);
        memcpy(board.serial, serial, sizeof board.serial);
    }
    board.voltage_limit_mv = VOLTAGE_LIMIT_MV;
    board.watchdog_default_ms = DEFAULT_WATCHDOG_MS;
    board.initial_watchdog_ms = (uint16_t)wd;
    board.initial_rate_hz = (uint16_t)rate;
    board.n_rates = (uint8_t)(sizeof RATES_HZ / sizeof RATES_HZ[0]);
    memcpy(board.rates_hz, RATES_HZ, sizeof RATES_HZ);

    if (pipe(wake) < 0) die("cannot create the wake pipe");
    wake_r = wake[0];
    wake_w = wake[1];
    fcntl(wake_r, F_SETFL, O_NONBLOCK);
    fcntl(wake_w, F_SETFL, O_NONBLOCK);
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    start_plant(python, scene, seed);
    if (record) {
        record_fp = fopen(record, "w");
        if (!record_fp) {
            fprintf(stderr, "rhino-fw: error: cannot write record file %s: %s\n", record, strerror(errno));
            stop_plant();
            return 1;
        }
        fprintf(record_fp, "device_time_us,state,fault");
        for (i = 0; i < board.n_motors; i++) {
            char name[9] = {0};
            memcpy(name, board.motors[i].name, 8);
            fprintf(record_fp, ",applied_mv_%s", name);
        }
        fprintf(record_fp, ",tool_f_r_n,tool_f_z_n,tool_tau_psi_nm\n");
    }
    open_pty();
    fprintf(stderr, "rhino-fw: scene %s, seed %s, %s\n", scene, seed, lockstep ? "lockstep" : "real time");

    tfd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    if (tfd < 0) die("cannot create a timerfd");
    core_init();
    while (!stop_requested) {
        struct pollfd fds[3];
        uint8_t none;
        uint32_t now32, due;
        uint32_t now = hal_time_us();
        if (!booted) {
            boot_now = now;
            booted = 1;
        }
        core_run(now);
        due = core_next_deadline_us(&none);
        {
            struct itimerspec its;
            memset(&its, 0, sizeof its);
            if (!none) {
                uint64_t ns = mono_ns();
                int64_t ahead;
                now32 = (uint32_t)(ns / 1000u);
                ahead = (int32_t)(due - now32);
                if (ahead <= 0) continue; /* already due */
                ns = (ns / 1000u + (uint64_t)ahead) * 1000u; /* the absolute deadline, on the us grid */
                its.it_value.tv_sec = (time_t)(ns / 1000000000ull);
                its.it_value.tv_nsec = (long)(ns % 1000000000ull);
            }
            timerfd_settime(tfd, TFD_TIMER_ABSTIME, &its, NULL); /* all zero: disarmed */
        }
        fds[0].fd = master_fd;
        fds[0].events = POLLIN;
        fds[1].fd = tfd;
        fds[1].events = POLLIN;
        fds[2].fd = wake_r;
        fds[2].events = POLLIN;
        if (poll(fds, 3, -1) < 0 && errno != EINTR) die("poll failed");
        if (fds[1].revents & POLLIN) {
            uint64_t expirations;
            ssize_t r = read(tfd, &expirations, sizeof expirations);
            (void)r;
        }
    }
    {
        const core_stats_t *st = core_stats();
        fprintf(stderr,
                "rhino-fw: stopped after %lu TELEMETRY, rx_errors %u, %llu output bytes nobody read, "
                "%llu late periods stepped without a fresh sample\n",
                (unsigned long)core_telemetry_seq(), core_rx_errors(), (unsigned long long)bytes_lost,
                (unsigned long long)samples_skipped);
        (void)st;
    }
    if (record_fp) fclose(record_fp);
    remove_link();
    stop_plant();
    return 0;
}
