/*
 * thmb_monitor_main.c - thmb-monitor: the thmb monitor as a SocketCAN (CAN FD) process.
 *
 *   thmb-monitor --can IFACE [--config FILE] [--node N] [--wait-us N] [--budget-ns N]
 *                [--heartbeat-ms N] [--telemetry-every N] [--quiet]
 *
 *   --can IFACE       CAN interface (vcan0, can0, ...); must be up with mtu 72 (CAN FD)
 *   --config FILE     thmb_config_t from the [monitor] table of FILE (thmb_config_file.h); default: the
 *                     paper's set-up (thmb_config_default())
 *   --node N          node id 1..127 (default 1): the COB-IDs of docs/frames.md
 *   --wait-us N       after a SYNC, wait at most N us for the cycle's frames (default 800, 1..10000000)
 *   --budget-ns N     step cost budget [ns] (thmb_config_t.budget_cycles on Linux; 0 = off, the default, or
 *                     the config file's value when this option is not given)
 *   --heartbeat-ms N  heartbeat period (default 100; 0 = only boot-up and stop)
 *   --telemetry-every N  send the three Telemetry frames for every N-th cycle only (default 1 = every cycle;
 *                     0 = never): on a real bus at 1 kHz the full answer needs CAN FD with an 8 Mbit/s data
 *                     phase (docs/frames.md, "Bus load"); the lock-step harness transport needs N = 1
 *   --quiet           no per-event log lines on stderr (the summary is still printed)
 *
 * Behaviour (docs/hil.md): a raw CAN_RAW socket with CAN FD frames and kernel filters (SYNC and every COB-ID
 * of this node, 11-bit data frames only). Fixed-step: each accepted SYNC opens a cycle (thmb_rx); the cycle
 * closes when its Desired, Encoder and Tacho frames are in, or when --wait-us expires, or when the next SYNC
 * arrives; the monitor then runs thmb_step(), measures its cost with CLOCK_MONOTONIC, calls thmb_note_cost()
 * and sends Status, EMCY (on a new detection) and the three Telemetry frames of that cycle (thmb_tx). It
 * never blocks forever (ppoll with a timeout; sends are non-blocking with a bounded retry) and never exits
 * on bad input: every frame gets a verdict that is counted. SIGINT/SIGTERM: heartbeat "stopped", a summary
 * line of all counters on stdout, exit 0.
 *
 * Exit status: 0 clean shutdown; 2 usage error; 3 configuration error (file syntax, or thmb_init() refused
 * it: the thmb_status_name() is printed); 4 socket error (no AF_CAN, no such interface, mtu not 72, bind,
 * filters; or the socket failed persistently while running).
 *
 * SPDX-License-Identifier: MIT
 */
#define _GNU_SOURCE

#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <net/if.h>
#include <poll.h>
#include <signal.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>

#include "thmb.h"
#include "thmb_config_file.h"
#include "thmb_rx.h"
#include "thmb_tx.h"

#define EXIT_CLEAN 0
#define EXIT_USAGE 2
#define EXIT_CONFIG 3
#define EXIT_SOCKET 4

#define DRAIN_MAX 256U           /* frames read per wake-up before the deadline is checked again */
#define SEND_RETRIES 20          /* bounded retry of a send on ENOBUFS/EAGAIN */
#define SOCKET_ERRORS_FATAL 1000U /* consecutive receive errors before giving up (exit 4) */
#define RCVBUF_BYTES (8 * 1024 * 1024)

static volatile sig_atomic_t g_stop = 0;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

typedef struct {
    const char *iface;
    const char *config;
    unsigned node;
    unsigned long wait_us;
    unsigned long budget_ns;
    bool budget_given;
    unsigned long heartbeat_ms;
    unsigned long telemetry_every;
    bool quiet;
} options_t;

/* Counters of the process (the monitor's and the receiver's are read from them at the end). */
typedef struct {
    uint64_t frames_in;        /* frames read from the socket */
    uint64_t cycles;           /* cycles closed and stepped */
    uint64_t timed_out;        /* cycles closed by the wait bound or the next SYNC */
    uint64_t step_status[64];  /* thmb_step() results by status code (0..63) */
    uint64_t frames_out;       /* frames sent */
    uint64_t emcy_out;         /* EMCY frames sent */
    uint64_t tx_range_errors;  /* cycles where thmb_tx_cycle() left a frame out */
    uint64_t tx_drops;         /* frames not sent after the bounded retry */
    uint64_t tel_skipped;      /* Telemetry frames left out by --telemetry-every */
    uint64_t kernel_drops;     /* frames the kernel dropped (socket queue full, SO_RXQ_OVFL) */
    uint64_t bad_reads;        /* reads that were not a CAN/CAN FD frame */
    uint64_t socket_errors;    /* receive errors */
} stats_t;

static void usage(FILE *f)
{
    fprintf(f, "usage: thmb-monitor --can IFACE [--config FILE] [--node N] [--wait-us N] [--budget-ns N]\n"
               "                    [--heartbeat-ms N] [--telemetry-every N] [--quiet]\n"
               "exit status: 0 clean shutdown, 2 usage, 3 configuration error, 4 socket error\n");
}

static bool parse_ulong(const char *s, unsigned long lo, unsigned long hi, unsigned long *out)
{
    char *end = NULL;
    if ((s == NULL) || (s[0] == '\0') || (s[0] == '-') || (s[0] == '+')) {
        return false;
    }
    errno = 0;
    const unsigned long v = strtoul(s, &end, 10);
    if ((errno != 0) || (*end != '\0') || (v < lo) || (v > hi)) {
        return false;
    }
    *out = v;
    return true;
}

static int parse_args(int argc, char **argv, options_t *o)
{
    memset(o, 0, sizeof(*o));
    o->node = 1U;
    o->wait_us = 800UL;
    o->heartbeat_ms = 100UL;
    o->telemetry_every = 1UL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = (i + 1 < argc) ? argv[i + 1] : NULL;
        unsigned long x = 0UL;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            exit(EXIT_CLEAN);
        } else if (strcmp(a, "--quiet") == 0) {
            o->quiet = true;
            continue;
        } else if (v == NULL) {
            fprintf(stderr, "thmb-monitor: option %s needs a value\n", a);
            return -1;
        } else if (strcmp(a, "--can") == 0) {
            o->iface = v;
        } else if (strcmp(a, "--config") == 0) {
            o->config = v;
        } else if (strcmp(a, "--node") == 0) {
            if (!parse_ulong(v, THMB_CAN_NODE_MIN, THMB_CAN_NODE_MAX, &x)) {
                fprintf(stderr, "thmb-monitor: --node must be 1..127, got '%s'\n", v);
                return -1;
            }
            o->node = (unsigned)x;
        } else if (strcmp(a, "--wait-us") == 0) {
            if (!parse_ulong(v, 1UL, 10000000UL, &o->wait_us)) {
                fprintf(stderr, "thmb-monitor: --wait-us must be 1..10000000, got '%s'\n", v);
                return -1;
            }
        } else if (strcmp(a, "--budget-ns") == 0) {
            if (!parse_ulong(v, 0UL, 4294967295UL, &o->budget_ns)) {
                fprintf(stderr, "thmb-monitor: --budget-ns must be 0..4294967295, got '%s'\n", v);
                return -1;
            }
            o->budget_given = true;
        } else if (strcmp(a, "--heartbeat-ms") == 0) {
            if (!parse_ulong(v, 0UL, 600000UL, &o->heartbeat_ms)) {
                fprintf(stderr, "thmb-monitor: --heartbeat-ms must be 0..600000, got '%s'\n", v);
                return -1;
            }
        } else if (strcmp(a, "--telemetry-every") == 0) {
            if (!parse_ulong(v, 0UL, 1000000UL, &o->telemetry_every)) {
                fprintf(stderr, "thmb-monitor: --telemetry-every must be 0..1000000, got '%s'\n", v);
                return -1;
            }
        } else {
            fprintf(stderr, "thmb-monitor: unknown option '%s'\n", a);
            return -1;
        }
        i++;
    }
    if (o->iface == NULL) {
        fprintf(stderr, "thmb-monitor: --can IFACE is required\n");
        return -1;
    }
    return 0;
}

static int64_t now_ns(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return ((int64_t)ts.tv_sec * 1000000000LL) + (int64_t)ts.tv_nsec;
}

/* Opens, configures and binds the CAN FD socket. Returns the fd, or -1 with a message printed. */
static int open_socket(const char *iface, unsigned node)
{
    const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        fprintf(stderr, "thmb-monitor: socket(PF_CAN): %s (no SocketCAN in this kernel? see docs/hil.md)\n",
                strerror(errno));
        return -1;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof(ifr));
    if (strlen(iface) >= sizeof(ifr.ifr_name)) {
        fprintf(stderr, "thmb-monitor: interface name too long: %s\n", iface);
        (void)close(fd);
        return -1;
    }
    (void)strncpy(ifr.ifr_name, iface, sizeof(ifr.ifr_name) - 1U);
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
        fprintf(stderr, "thmb-monitor: interface %s: %s\n", iface, strerror(errno));
        (void)close(fd);
        return -1;
    }
    const int ifindex = ifr.ifr_ifindex;
    if ((ioctl(fd, SIOCGIFMTU, &ifr) < 0) || (ifr.ifr_mtu != (int)CANFD_MTU)) {
        fprintf(stderr, "thmb-monitor: %s has mtu %d: CAN FD needs mtu %d (ip link set %s mtu 72)\n", iface,
                ifr.ifr_mtu, (int)CANFD_MTU, iface);
        (void)close(fd);
        return -1;
    }
    const int one = 1;
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &one, sizeof(one)) < 0) {
        fprintf(stderr, "thmb-monitor: CAN_RAW_FD_FRAMES: %s\n", strerror(errno));
        (void)close(fd);
        return -1;
    }
    /* Kernel filters: SYNC, and every 11-bit data frame addressed to this node (function code any);
     * extended and remote frames never match (their flag bits are in the mask). */
    struct can_filter flt[2];
    flt[0].can_id = THMB_CAN_SYNC_ID;
    flt[0].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    flt[1].can_id = (canid_t)node;
    flt[1].can_mask = THMB_CAN_NODE_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, flt, sizeof(flt)) < 0) {
        fprintf(stderr, "thmb-monitor: CAN_RAW_FILTER: %s\n", strerror(errno));
        (void)close(fd);
        return -1;
    }
    /* A large receive queue (bursts of junk), and the kernel's drop counter in every message. */
    const int rcvbuf = RCVBUF_BYTES;
    if (setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof(rcvbuf)) < 0) {
        (void)setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof(rcvbuf));
    }
    (void)setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof(one));
    const int flags = fcntl(fd, F_GETFL, 0);
    if ((flags < 0) || (fcntl(fd, F_SETFL, flags | O_NONBLOCK) < 0)) {
        fprintf(stderr, "thmb-monitor: O_NONBLOCK: %s\n", strerror(errno));
        (void)close(fd);
        return -1;
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof(addr));
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof(addr)) < 0) {
        fprintf(stderr, "thmb-monitor: bind %s: %s\n", iface, strerror(errno));
        (void)close(fd);
        return -1;
    }
    return fd;
}

/* Sends one frame with a bounded retry; returns true when it went out. */
static bool send_frame(int fd, const thmb_can_frame_t *f)
{
    struct canfd_frame cf;
    memset(&cf, 0, sizeof(cf));
    cf.can_id = f->id;
    cf.len = f->len;
    cf.flags = CANFD_BRS;
    memcpy(cf.data, f->data, f->len);
    for (int attempt = 0; attempt < SEND_RETRIES; attempt++) {
        const ssize_t n = send(fd, &cf, sizeof(cf), MSG_DONTWAIT);
        if (n == (ssize_t)sizeof(cf)) {
            return true;
        }
        if ((n < 0) && (errno != ENOBUFS) && (errno != EAGAIN) && (errno != EINTR)) {
            break;
        }
        struct pollfd pfd = {fd, POLLOUT, 0};
        (void)poll(&pfd, 1, 1); /* at most 1 ms per retry */
    }
    return false;
}

typedef struct {
    int fd;
    thmb_t mon;
    thmb_rx_t rx;
    thmb_tx_t tx;
    stats_t st;
    int64_t wait_ns;  /* --wait-us */
    uint32_t telemetry_every; /* --telemetry-every */
    int64_t deadline; /* when the open cycle expires (CLOCK_MONOTONIC ns) */
    bool quiet;
} app_t;

/* Runs the monitor on one closed cycle and sends its answer. */
static void do_cycle(app_t *a, const thmb_rx_cycle_t *c)
{
    thmb_output_t out;
    thmb_diag_t diag;
    uint32_t counters[THMB_CAN_REASONS];
    thmb_can_frame_t frames[THMB_TX_MAX_FRAMES];
    uint32_t n = 0U;
    memset(&out, 0, sizeof(out));
    const int64_t t0 = now_ns();
    const thmb_status_t st = thmb_step(&a->mon, &c->in, &out);
    const int64_t dt = now_ns() - t0;
    const uint32_t cost = (dt < 0) ? 0U : ((dt > (int64_t)UINT32_MAX) ? UINT32_MAX : (uint32_t)dt);
    (void)thmb_note_cost(&a->mon, cost, &out);
    (void)thmb_get_diag(&a->mon, &diag);
    (void)thmb_rx_get_counters(&a->rx, counters);
    a->st.cycles++;
    a->st.timed_out += c->timed_out ? 1U : 0U;
    a->st.step_status[((unsigned)st < 64U) ? (unsigned)st : 63U]++;
    if (thmb_tx_cycle(&a->tx, st, &out, c, counters, &diag, frames, &n) != THMB_OK) {
        a->st.tx_range_errors++;
    }
    const bool tel = (a->telemetry_every != 0U) && ((c->in.cycle % a->telemetry_every) == 0U);
    for (uint32_t i = 0U; i < n; i++) {
        const uint32_t fn = frames[i].id & ~THMB_CAN_NODE_MASK;
        if (!tel && ((fn == 0x280U) || (fn == 0x380U) || (fn == 0x480U))) {
            a->st.tel_skipped++;
            continue;
        }
        if (send_frame(a->fd, &frames[i])) {
            a->st.frames_out++;
            a->st.emcy_out += ((frames[i].id & ~THMB_CAN_NODE_MASK) == THMB_CAN_SYNC_ID) ? 1U : 0U;
        } else {
            a->st.tx_drops++;
        }
    }
    if (!a->quiet && ((out.flags & THMB_FLAG_NEW_FAULT) != 0U)) {
        fprintf(stderr, "thmb-monitor: cycle %" PRIu32 ": new detection, isolation %u %u %u\n", c->in.cycle,
                (unsigned)out.joint[0].isolation, (unsigned)out.joint[1].isolation,
                (unsigned)out.joint[2].isolation);
    }
}

static void send_heartbeat(app_t *a, uint8_t state)
{
    thmb_can_frame_t f;
    if (thmb_tx_heartbeat(&a->tx, state, &f) == THMB_OK) {
        if (send_frame(a->fd, &f)) {
            a->st.frames_out++;
        } else {
            a->st.tx_drops++;
        }
    }
}

/* Reads every queued frame (at most DRAIN_MAX). Returns false on a persistent socket failure. */
static bool drain(app_t *a, uint32_t *consecutive_errors)
{
    for (uint32_t k = 0U; k < DRAIN_MAX; k++) {
        struct canfd_frame cf;
        char ctrl[CMSG_SPACE(sizeof(uint32_t))];
        struct iovec iov = {&cf, sizeof(cf)};
        struct msghdr msg;
        memset(&msg, 0, sizeof(msg));
        msg.msg_iov = &iov;
        msg.msg_iovlen = 1;
        msg.msg_control = ctrl;
        msg.msg_controllen = sizeof(ctrl);
        const ssize_t n = recvmsg(a->fd, &msg, MSG_DONTWAIT);
        if (n < 0) {
            if ((errno == EAGAIN) || (errno == EWOULDBLOCK) || (errno == EINTR)) {
                *consecutive_errors = 0U;
                return true;
            }
            a->st.socket_errors++;
            (*consecutive_errors)++;
            if (!a->quiet) {
                fprintf(stderr, "thmb-monitor: recvmsg: %s\n", strerror(errno));
            }
            struct timespec pause = {0, 10000000L};
            (void)nanosleep(&pause, NULL);
            return *consecutive_errors < SOCKET_ERRORS_FATAL;
        }
        *consecutive_errors = 0U;
        for (struct cmsghdr *cm = CMSG_FIRSTHDR(&msg); cm != NULL; cm = CMSG_NXTHDR(&msg, cm)) {
            if ((cm->cmsg_level == SOL_SOCKET) && (cm->cmsg_type == SO_RXQ_OVFL)) {
                uint32_t drops = 0U;
                memcpy(&drops, CMSG_DATA(cm), sizeof(drops));
                a->st.kernel_drops = drops; /* the kernel's running total for this socket */
            }
        }
        if ((n != (ssize_t)CAN_MTU) && (n != (ssize_t)CANFD_MTU)) {
            a->st.bad_reads++;
            continue;
        }
        a->st.frames_in++;
        const size_t len = (cf.len <= CANFD_MAX_DLEN) ? cf.len : (size_t)CANFD_MAX_DLEN;
        thmb_rx_cycle_t closed;
        const thmb_can_reason_t r = thmb_rx_frame(&a->rx, cf.can_id, cf.data, len, &closed);
        if (closed.valid) {
            do_cycle(a, &closed);
        }
        if ((r == THMB_CAN_ACCEPTED) && (thmb_rx_kind_of(&a->rx, cf.can_id) == THMB_RX_SYNC)) {
            a->deadline = now_ns() + a->wait_ns; /* the wait bound of the cycle this SYNC opened */
        }
    }
    return true;
}

static void print_summary(const app_t *a)
{
    uint32_t c[THMB_CAN_REASONS];
    thmb_diag_t d;
    (void)thmb_rx_get_counters(&a->rx, c);
    (void)thmb_get_diag(&a->mon, &d);
    printf("thmb-monitor: summary: cycles=%" PRIu64 " timed_out=%" PRIu64 " step_ok=%" PRIu64
           " step_cycle_repeat=%" PRIu64 " step_desired=%" PRIu64 " frames_in=%" PRIu64 " frames_out=%" PRIu64
           " emcy=%" PRIu64 " detections=%" PRIu32,
           a->st.cycles, a->st.timed_out, a->st.step_status[THMB_OK], a->st.step_status[THMB_ERR_CYCLE_REPEAT],
           a->st.step_status[THMB_ERR_DESIRED], a->st.frames_in, a->st.frames_out, a->st.emcy_out, d.detections);
    for (int r = 0; r < (int)THMB_CAN_REASONS; r++) {
        char name[32];
        const char *s = thmb_can_reason_name(r);
        size_t k = 0U;
        for (; (s[k] != '\0') && (k < sizeof(name) - 1U); k++) {
            name[k] = (char)(((s[k] >= 'A') && (s[k] <= 'Z')) ? (s[k] - 'A' + 'a') : s[k]);
        }
        name[k] = '\0';
        printf(" %s=%" PRIu32, name, c[r]);
    }
    printf(" kernel_drops=%" PRIu64 " bad_reads=%" PRIu64 " tx_drops=%" PRIu64 " tx_range_errors=%" PRIu64
           " telemetry_skipped=%" PRIu64 " socket_errors=%" PRIu64 " cost_worst_ns=%" PRIu32 " overruns=%" PRIu32 "\n",
           a->st.kernel_drops, a->st.bad_reads, a->st.tx_drops, a->st.tx_range_errors, a->st.tel_skipped,
           a->st.socket_errors, d.cost_worst, d.overruns);
    (void)fflush(stdout);
}

static app_t g_app; /* thmb_t and the buffers are static, as on a target */

int main(int argc, char **argv)
{
    options_t o;
    if (parse_args(argc, argv, &o) != 0) {
        usage(stderr);
        return EXIT_USAGE;
    }
    app_t *a = &g_app;
    a->quiet = o.quiet;

    thmb_config_t cfg;
    thmb_config_default(&cfg);
    {
        char err[256];
        if (thmb_config_table_check(err, sizeof(err)) != 0) {
            fprintf(stderr, "thmb-monitor: internal: config reader %s\n", err);
            return EXIT_CONFIG;
        }
    }
    if (o.config != NULL) {
        char err[256];
        const int line = thmb_config_load(o.config, &cfg, err, sizeof(err));
        if (line != 0) {
            if (line > 0) {
                fprintf(stderr, "thmb-monitor: config %s:%d: %s\n", o.config, line, err);
            } else {
                fprintf(stderr, "thmb-monitor: config %s: %s\n", o.config, err);
            }
            return EXIT_CONFIG;
        }
    }
    if (o.budget_given) {
        cfg.budget_cycles = (uint32_t)o.budget_ns;
    }
    const thmb_status_t ist = thmb_init(&a->mon, &cfg);
    if (ist != THMB_OK) {
        fprintf(stderr, "thmb-monitor: thmb_init refused the configuration: %s (%d)\n", thmb_status_name((int)ist),
                (int)ist);
        return EXIT_CONFIG;
    }
    if ((thmb_rx_init(&a->rx, (uint8_t)o.node) != THMB_OK) || (thmb_tx_init(&a->tx, (uint8_t)o.node) != THMB_OK)) {
        fprintf(stderr, "thmb-monitor: bad node %u\n", o.node);
        return EXIT_USAGE;
    }

    /* Signals: blocked except inside ppoll(), so a stop request can never be missed between checks. */
    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    (void)sigemptyset(&sa.sa_mask);
    (void)sigaction(SIGINT, &sa, NULL);
    (void)sigaction(SIGTERM, &sa, NULL);
    (void)signal(SIGPIPE, SIG_IGN);
    sigset_t block, waitmask;
    (void)sigemptyset(&block);
    (void)sigaddset(&block, SIGINT);
    (void)sigaddset(&block, SIGTERM);
    (void)sigprocmask(SIG_BLOCK, &block, &waitmask);
    (void)sigdelset(&waitmask, SIGINT);
    (void)sigdelset(&waitmask, SIGTERM);

    a->fd = open_socket(o.iface, o.node);
    if (a->fd < 0) {
        return EXIT_SOCKET;
    }
    send_heartbeat(a, THMB_HB_BOOTUP);
    fprintf(stderr, "thmb-monitor: ready on %s node %u (wait %lu us, budget %" PRIu32 " ns, mode %u)\n", o.iface,
            o.node, o.wait_us, cfg.budget_cycles, (unsigned)cfg.mode);

    a->wait_ns = (int64_t)o.wait_us * 1000LL;
    a->telemetry_every = (uint32_t)o.telemetry_every;
    const int64_t hb_ns = (int64_t)o.heartbeat_ms * 1000000LL;
    int64_t next_hb = now_ns() + hb_ns;
    uint32_t errors = 0U;
    int rc = EXIT_CLEAN;
    while (g_stop == 0) {
        const int64_t now = now_ns();
        int64_t timeout = 100000000LL; /* wake at least every 100 ms */
        if (thmb_rx_is_open(&a->rx)) {
            timeout = a->deadline - now;
        }
        if ((hb_ns > 0) && ((next_hb - now) < timeout)) {
            timeout = next_hb - now;
        }
        if (timeout < 0) {
            timeout = 0;
        }
        struct timespec ts = {(time_t)(timeout / 1000000000LL), (long)(timeout % 1000000000LL)};
        struct pollfd pfd = {a->fd, POLLIN, 0};
        const int pr = ppoll(&pfd, 1, &ts, &waitmask);
        if ((pr < 0) && (errno != EINTR)) {
            fprintf(stderr, "thmb-monitor: ppoll: %s\n", strerror(errno));
            rc = EXIT_SOCKET;
            break;
        }
        if ((pr > 0) && ((pfd.revents & (POLLERR | POLLHUP | POLLNVAL)) != 0) && ((pfd.revents & POLLIN) == 0)) {
            a->st.socket_errors++;
            if (++errors >= SOCKET_ERRORS_FATAL) {
                fprintf(stderr, "thmb-monitor: socket failed persistently\n");
                rc = EXIT_SOCKET;
                break;
            }
            struct timespec pause = {0, 10000000L};
            (void)nanosleep(&pause, NULL);
        }
        if ((pr > 0) && ((pfd.revents & POLLIN) != 0)) {
            /* Drain in bounded batches; a cycle opened by a SYNC in this batch starts its wait bound now. */
            if (!drain(a, &errors)) {
                fprintf(stderr, "thmb-monitor: socket failed persistently\n");
                rc = EXIT_SOCKET;
                break;
            }
        }
        if (thmb_rx_is_open(&a->rx) && (now_ns() >= a->deadline)) {
            thmb_rx_cycle_t closed;
            if (thmb_rx_expire(&a->rx, &closed)) {
                do_cycle(a, &closed);
            }
        }
        if ((hb_ns > 0) && (now_ns() >= next_hb)) {
            send_heartbeat(a, THMB_HB_OPERATIONAL);
            next_hb = now_ns() + hb_ns;
        }
    }
    send_heartbeat(a, THMB_HB_STOPPED);
    print_summary(a);
    (void)close(a->fd);
    return rc;
}
