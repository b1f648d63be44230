/*
 * thmb_monitor_main.c - thmb-monitor: the thmb monitor as a SocketCAN (CAN FD) process.
 *
 *   thmb-monitor --can IFACE [--config FILE] [--node N] [--wait-us N] [--budget-ns N]
 *                [--heartbeat-ms N] [--telemetry-every N] [--quiet]
 *
 *   --can IFACE       CAN interface (vcan0, can0, ...); must be up with mtu 72 (CAN FD)
 *   --config FILE     thmb_config_t from the [monitor] table of FILE (thmb_config_file.h); default: the
 *                     paper's set-up (thmb_config_default())
 *   --node N          node id 1..127, 1..63 for a robot of more than 3 joints (default 1): the COB-IDs of docs/frames.md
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
 * on bad input: every frame gets a verdict that is counted. What happens to a frame and to a closed cycle is
 * thmb_daemon.c (no sockets: test/fuzz/fuzz_daemon.c fuzzes it); this file is the socket, clock and signal side. SIGINT/SIGTERM: heartbeat "stopped", a summary
 * line of all counters on stdout, exit 0.
 *
 * Exit status: 0 clean shutdown; 2 usage error; 3 configuration error (file syntax, or thmb_init() refused
 * it: the thmb_status_name() is printed); 4 socket error (no AF_CAN, no such interface, mtu not 72, bind,
 * filters; or the socket failed persistently while running).
 *
 * Output: stderr carries the diagnostics (one line each, "thmb-monitor: ..."); stdout carries the --help text
 * and the one summary line, which is written with a single checked write and flush (a failure is reported on
 * stderr). errno: POSIX calls (socket, ioctl, send, recvmsg, ppoll, ...) set it only when they fail, so it
 * is read once, into a local, right after a call has reported failure, before anything else can change it.
 *
 * SPDX-License-Identifier: MIT
 */
/* MISRA-DEVIATION(Rule 2.5): _GNU_SOURCE is not used by this file but read by the glibc headers included
 * below (it must precede them): under -std=c99 they declare ppoll(), sigset_t, clock_gettime(), nanosleep(),
 * struct ifreq, SO_RCVBUFFORCE and SO_RXQ_OVFL only when it is defined. */
/* cppcheck-suppress misra-c2012-2.5 */
#define _GNU_SOURCE

#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <net/if.h>
#include <poll.h>
#include <signal.h>
#include <stdarg.h>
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
#include "thmb_daemon.h"
#include <thmb_frames_map.h>
#include "thmb_rx.h"
#include "thmb_tx.h"

#define EXIT_CLEAN 0
#define EXIT_USAGE 2
#define EXIT_CONFIG 3
#define EXIT_SOCKET 4

#define DRAIN_MAX 256U            /* frames read per wake-up before the deadline is checked again */
#define SEND_RETRIES 20U          /* bounded retry of a send on ENOBUFS/EAGAIN */
#define SOCKET_ERRORS_FATAL 1000U /* consecutive receive errors before giving up (exit 4) */
#define RCVBUF_BYTES (8 * 1024 * 1024)
#define CTRL_WORDS 8U             /* recvmsg() control buffer [8-byte words]: the SO_RXQ_OVFL message needs
                                   * CMSG_SPACE(4) = 24 bytes on LP64, 16 on ILP32 */
#define SUMMARY_MAX 1024U         /* the summary line: 772 characters with every counter at its maximum */
#define ERR_MAX 256U              /* a config reader message */

#define NS_PER_S 1000000000LL
#define NS_PER_MS 1000000LL
#define NS_PER_US 1000LL
#define IDLE_WAKE_NS 100000000LL  /* wake at least every 100 ms */
#define ERROR_PAUSE_NS 10000000L  /* pause after a socket error [ns] */

/* Function code (COB-ID without the node bits) of the EMCY frame, from thmb.dbc. */
#define FC_EMCY (THMB_FRAMES_EMCY_FRAME_ID & ~THMB_CAN_NODE_MASK)

static volatile sig_atomic_t g_stop = 0;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

/* ---- output ---------------------------------------------------------------------------------------------- */

/* diag() and line_add() are printf-style: gcc and clang check every call against its format (-Wformat). */
static void diag(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

/* Prints one formatted diagnostic on stderr. stderr is the last channel this process has: a failed write to
 * it cannot be reported anywhere, and nothing the daemon does (its bus answers, its exit status, the summary
 * on stdout) depends on its log, so vfprintf()'s result is deliberately discarded here, and only here. */
static void diag(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    (void)vfprintf(stderr, fmt, ap);
    va_end(ap);
}

/* Writes s to stdout and flushes it. Returns false (and says so on stderr) when either failed. */
static bool write_stdout(const char *s)
{
    bool ok = fputs(s, stdout) >= 0;
    if (ok) {
        ok = fflush(stdout) == 0;
    }
    if (!ok) {
        const int err = errno;
        diag("thmb-monitor: cannot write to stdout: %s\n", strerror(err));
    }
    return ok;
}

/* A line built piecewise with checked formatting (see line_add). */
typedef struct {
    char text[SUMMARY_MAX];
    size_t len;
    bool truncated;
} line_t;

/* Appends a formatted piece; a piece that does not fit is left out and marks the line truncated. */
static void line_add(line_t *l, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void line_add(line_t *l, const char *fmt, ...)
{
    if (!l->truncated) {
        const size_t room = SUMMARY_MAX - l->len;
        va_list ap;
        va_start(ap, fmt);
        const int n = vsnprintf(&l->text[l->len], room, fmt, ap);
        va_end(ap);
        if ((n < 0) || ((size_t)n >= room)) {
            l->truncated = true;
            l->text[l->len] = '\0';
        } else {
            l->len += (size_t)n;
        }
    }
}

/* ---- command line ---------------------------------------------------------------------------------------- */

typedef enum { OPT_NODE, OPT_WAIT_US, OPT_BUDGET_NS, OPT_HEARTBEAT_MS, OPT_TELEMETRY_EVERY, OPT_NUMERIC } num_opt_t;

typedef struct {
    const char *name;
    unsigned long lo;
    unsigned long hi;
    unsigned long dflt;
} num_spec_t;

/* The numeric options, in num_opt_t order: name, accepted range, default. */
static const num_spec_t num_specs[OPT_NUMERIC] = {
    {"--node", THMB_CAN_NODE_MIN, THMB_FMAP_NODE_MAX, THMB_CAN_NODE_DEFAULT},
    {"--wait-us", 1UL, 10000000UL, 800UL},
    {"--budget-ns", 0UL, 4294967295UL, 0UL},
    {"--heartbeat-ms", 0UL, 600000UL, 100UL},
    {"--telemetry-every", 0UL, 1000000UL, 1UL},
};

typedef struct {
    const char *iface;
    const char *config;
    unsigned long num[OPT_NUMERIC]; /* the numeric options, by num_opt_t */
    bool budget_given;
    bool quiet;
} options_t;

typedef enum { ARGS_RUN, ARGS_HELP, ARGS_BAD } args_t;

/* Parses a decimal in lo..hi (no sign, nothing after it) into *out; false leaves *out alone. */
static bool parse_ulong(const char *s, unsigned long lo, unsigned long hi, unsigned long *out)
{
    char *end = NULL;
    if ((s == NULL) || (s[0] == '\0') || (s[0] == '-') || (s[0] == '+')) {
        return false;
    }
    errno = 0;
    const unsigned long v = strtoul(s, &end, 10);
    if (errno != 0) {
        return false; /* ERANGE */
    }
    if ((*end != '\0') || (v < lo) || (v > hi)) {
        return false;
    }
    *out = v;
    return true;
}

/* The numeric option named a; OPT_NUMERIC if a is none of them. */
static num_opt_t find_num_opt(const char *a)
{
    num_opt_t found = OPT_NUMERIC;
    for (size_t k = 0U; k < (size_t)OPT_NUMERIC; k++) {
        if (strcmp(a, num_specs[k].name) == 0) {
            found = (num_opt_t)k;
        }
    }
    return found;
}

/* An option with a value v (not NULL). Returns false with a message on a bad or unknown option. */
static bool parse_valued(const char *a, const char *v, options_t *o)
{
    if (strcmp(a, "--can") == 0) {
        o->iface = v;
        return true;
    }
    if (strcmp(a, "--config") == 0) {
        o->config = v;
        return true;
    }
    const num_opt_t k = find_num_opt(a);
    if (k == OPT_NUMERIC) {
        diag("thmb-monitor: unknown option '%s'\n", a);
        return false;
    }
    const num_spec_t *spec = &num_specs[k];
    if (!parse_ulong(v, spec->lo, spec->hi, &o->num[k])) {
        diag("thmb-monitor: %s must be %lu..%lu, got '%s'\n", a, spec->lo, spec->hi, v);
        return false;
    }
    if (k == OPT_BUDGET_NS) {
        o->budget_given = true;
    }
    return true;
}

/* argv[i] with its value v (argv[i + 1], NULL after the last). Sets *used to the arguments it takes. */
static args_t parse_option(const char *a, const char *v, options_t *o, int *used)
{
    args_t r = ARGS_RUN;
    *used = 2;
    if ((strcmp(a, "--help") == 0) || (strcmp(a, "-h") == 0)) {
        r = ARGS_HELP;
    } else if (strcmp(a, "--quiet") == 0) {
        o->quiet = true;
        *used = 1;
    } else if (v == NULL) {
        diag("thmb-monitor: option %s needs a value\n", a);
        r = ARGS_BAD;
    } else if (!parse_valued(a, v, o)) {
        r = ARGS_BAD;
    } else {
        /* option and value taken */
    }
    return r;
}

/* The command line into *o (defaults first). ARGS_HELP for --help / -h; ARGS_BAD after printing why. */
static args_t parse_args(int argc, char **argv, options_t *o)
{
    (void)memset(o, 0, sizeof(*o));
    for (size_t k = 0U; k < (size_t)OPT_NUMERIC; k++) {
        o->num[k] = num_specs[k].dflt;
    }
    args_t r = ARGS_RUN;
    int i = 1;
    while ((r == ARGS_RUN) && (i < argc)) {
        int used = 0;
        r = parse_option(argv[i], ((i + 1) < argc) ? argv[i + 1] : NULL, o, &used);
        i += used;
    }
    if ((r == ARGS_RUN) && (o->iface == NULL)) {
        diag("thmb-monitor: --can IFACE is required\n");
        r = ARGS_BAD;
    }
    return r;
}

/* ---- clock ----------------------------------------------------------------------------------------------- */

static int64_t now_ns(void)
{
    struct timespec ts = {0, 0};
    /* CLOCK_MONOTONIC is mandatory on Linux and POSIX.1-2008, so this call cannot fail (EINVAL is for an
     * unknown clock); ts stays 0 if it ever did, which only shortens the next wait. */
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return ((int64_t)ts.tv_sec * NS_PER_S) + (int64_t)ts.tv_nsec;
}

static struct timespec ns_to_timespec(int64_t ns)
{
    const int64_t sec = ns / NS_PER_S;
    const int64_t rem = ns % NS_PER_S;
    struct timespec ts;
    ts.tv_sec = (time_t)sec;
    ts.tv_nsec = (long)rem;
    return ts;
}

/* A short pause after a socket error (an interrupted pause is only shorter: nanosleep's result is not
 * needed). */
static void error_pause(void)
{
    const struct timespec pause = {0, ERROR_PAUSE_NS};
    (void)nanosleep(&pause, NULL);
}

/* ---- socket ---------------------------------------------------------------------------------------------- */

/* Finds the interface's index and checks its mtu (CAN FD: 72). */
static bool find_interface(int fd, const char *iface, int *ifindex)
{
    struct ifreq ifr;
    (void)memset(&ifr, 0, sizeof(ifr));
    if (strlen(iface) >= sizeof(ifr.ifr_name)) {
        diag("thmb-monitor: interface name too long: %s\n", iface);
        return false;
    }
    (void)strncpy(ifr.ifr_name, iface, sizeof(ifr.ifr_name) - 1U);
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
        const int err = errno;
        diag("thmb-monitor: interface %s: %s\n", iface, strerror(err));
        return false;
    }
    *ifindex = ifr.ifr_ifindex;
    if ((ioctl(fd, SIOCGIFMTU, &ifr) < 0) || (ifr.ifr_mtu != (int)CANFD_MTU)) {
        diag("thmb-monitor: %s has mtu %d: CAN FD needs mtu %d (ip link set %s mtu 72)\n", iface, ifr.ifr_mtu,
             (int)CANFD_MTU, iface);
        return false;
    }
    return true;
}

/* CAN FD frames, and the kernel filters: SYNC, and every 11-bit data frame addressed to this node (function
 * code any); extended and remote frames never match (their flag bits are in the mask). */
static bool set_frames_and_filters(int fd, unsigned long node)
{
    const int one = 1;
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &one, sizeof(one)) < 0) {
        const int err = errno;
        diag("thmb-monitor: CAN_RAW_FD_FRAMES: %s\n", strerror(err));
        return false;
    }
    struct can_filter flt[2];
    flt[0].can_id = THMB_CAN_SYNC_ID;
    flt[0].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    flt[1].can_id = (canid_t)node;
    flt[1].can_mask = THMB_CAN_NODE_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, flt, sizeof(flt)) < 0) {
        const int err = errno;
        diag("thmb-monitor: CAN_RAW_FILTER: %s\n", strerror(err));
        return false;
    }
    return true;
}

/* A large receive queue (bursts of junk), and the kernel's drop counter in every message. Best effort:
 * SO_RCVBUFFORCE needs CAP_NET_ADMIN (then SO_RCVBUF, capped by net.core.rmem_max), and without either the
 * default queue still works; without SO_RXQ_OVFL the kernel_drops count stays 0. Their results are not
 * needed. */
static void set_receive_queue(int fd)
{
    const int one = 1;
    const int rcvbuf = RCVBUF_BYTES;
    if (setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof(rcvbuf)) < 0) {
        (void)setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof(rcvbuf));
    }
    (void)setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof(one));
}

static bool set_nonblocking(int fd)
{
    const int flags = fcntl(fd, F_GETFL, 0);
    bool ok = flags >= 0;
    if (ok) {
        const unsigned int nonblock = (unsigned int)flags | (unsigned int)O_NONBLOCK;
        ok = fcntl(fd, F_SETFL, (int)nonblock) >= 0;
    }
    if (!ok) {
        const int err = errno;
        diag("thmb-monitor: O_NONBLOCK: %s\n", strerror(err));
    }
    return ok;
}

static bool bind_interface(int fd, const char *iface, int ifindex)
{
    struct sockaddr_can addr;
    (void)memset(&addr, 0, sizeof(addr));
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof(addr)) < 0) {
        const int err = errno;
        diag("thmb-monitor: bind %s: %s\n", iface, strerror(err));
        return false;
    }
    return true;
}

/* Configures and binds an open CAN_RAW socket; false after printing why. */
static bool setup_socket(int fd, const char *iface, unsigned long node)
{
    int ifindex = 0;
    if (!find_interface(fd, iface, &ifindex)) {
        return false;
    }
    if (!set_frames_and_filters(fd, node)) {
        return false;
    }
    set_receive_queue(fd);
    if (!set_nonblocking(fd)) {
        return false;
    }
    return bind_interface(fd, iface, ifindex);
}

/* Opens, configures and binds the CAN FD socket. Returns the fd, or -1 with a message printed. */
static int open_socket(const char *iface, unsigned long node)
{
    int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        const int err = errno;
        diag("thmb-monitor: socket(PF_CAN): %s (no SocketCAN in this kernel? see docs/hil.md)\n", strerror(err));
    } else if (!setup_socket(fd, iface, node)) {
        (void)close(fd); /* never used: nothing to flush, the error is already reported */
        fd = -1;
    } else {
        /* ready */
    }
    return fd;
}

/* Sends one frame with a bounded retry (ENOBUFS, EAGAIN, EINTR, a short write); true when it went out. */
static bool send_frame(int fd, const thmb_can_frame_t *f)
{
    struct canfd_frame cf;
    (void)memset(&cf, 0, sizeof(cf));
    cf.can_id = f->id;
    cf.len = f->len;
    cf.flags = CANFD_BRS;
    (void)memcpy(cf.data, f->data, f->len);
    bool sent = false;
    bool retry = true;
    for (uint32_t attempt = 0U; (attempt < SEND_RETRIES) && retry; attempt++) {
        const ssize_t n = send(fd, &cf, sizeof(cf), MSG_DONTWAIT);
        const int err = (n < 0) ? errno : 0;
        sent = n == (ssize_t)sizeof(cf);
        retry = (!sent) && ((n >= 0) || (err == ENOBUFS) || (err == EAGAIN) || (err == EINTR));
        if (retry) {
            struct pollfd pfd = {fd, POLLOUT, 0};
            (void)poll(&pfd, 1, 1); /* at most 1 ms per retry; the next send tells whether there is room */
        }
    }
    return sent;
}

/* ---- the monitor process --------------------------------------------------------------------------------- */

/* Counters of the socket side (the per-frame/per-cycle ones are thmb_daemon_t's, the monitor's and the
 * receiver's are read from them at the end). */
typedef struct {
    uint64_t frames_out;                      /* frames sent */
    uint64_t emcy_out;                        /* EMCY frames sent */
    uint64_t tx_drops;                        /* frames not sent after the bounded retry */
    uint64_t kernel_drops;                    /* frames the kernel dropped (socket queue full, SO_RXQ_OVFL) */
    uint64_t bad_reads;                       /* reads that were not a CAN/CAN FD frame */
    uint64_t socket_errors;                   /* receive errors */
} stats_t;

typedef struct {
    int fd;
    thmb_daemon_t d;              /* monitor, receiver, transmitter and their counters (thmb_daemon.h) */
    thmb_daemon_answer_t ans;     /* the answer of the cycle being closed */
    stats_t st;
    int64_t wait_ns;              /* --wait-us */
    int64_t hb_ns;                /* --heartbeat-ms (0: off) */
    int64_t deadline;             /* when the open cycle expires (CLOCK_MONOTONIC ns) */
    int64_t next_hb;              /* when the next heartbeat is due */
    uint32_t consecutive_errors;  /* socket errors in a row (exit 4 at SOCKET_ERRORS_FATAL) */
    bool quiet;
} app_t;

/* Sends the answer of a closed cycle (a->ans: thmb_daemon_frame() / thmb_daemon_expire() built it). */
static void send_answer(app_t *a)
{
    const thmb_daemon_answer_t *ans = &a->ans;
    for (uint32_t i = 0U; i < ans->n_frames; i++) {
        if (send_frame(a->fd, &ans->frames[i])) {
            a->st.frames_out++;
            a->st.emcy_out += ((ans->frames[i].id & ~THMB_CAN_NODE_MASK) == FC_EMCY) ? 1U : 0U;
        } else {
            a->st.tx_drops++;
        }
    }
    if ((!a->quiet) && ((ans->out.flags & THMB_FLAG_NEW_FAULT) != 0U)) {
        diag("thmb-monitor: cycle %" PRIu32 ": new detection, isolation %u %u %u\n", ans->cycle.in.cycle,
             (unsigned)ans->out.joint[0].isolation, (unsigned)ans->out.joint[1].isolation,
             (unsigned)ans->out.joint[2].isolation);
    }
}

static void send_heartbeat(app_t *a, uint8_t state)
{
    thmb_can_frame_t f;
    if (thmb_tx_heartbeat(&a->d.tx, state, &f) == THMB_OK) {
        if (send_frame(a->fd, &f)) {
            a->st.frames_out++;
        } else {
            a->st.tx_drops++;
        }
    }
}

/* The kernel's running drop total for this socket, from the SO_RXQ_OVFL control message. */
static void note_drops(app_t *a, struct msghdr *msg)
{
    for (struct cmsghdr *cm = CMSG_FIRSTHDR(msg); cm != NULL; cm = CMSG_NXTHDR(msg, cm)) {
        if ((cm->cmsg_level == SOL_SOCKET) && (cm->cmsg_type == SO_RXQ_OVFL)) {
            uint32_t drops = 0U;
            (void)memcpy(&drops, CMSG_DATA(cm), sizeof(drops));
            a->st.kernel_drops = drops;
        }
    }
}

/* Reads one message into *cf. Returns its length, or -1 with *err the errno of the failed recvmsg(). */
static ssize_t receive(app_t *a, struct canfd_frame *cf, int *err)
{
    uint64_t ctrl[CTRL_WORDS]; /* 8-byte words: aligned for struct cmsghdr */
    struct iovec iov;
    struct msghdr msg;
    iov.iov_base = cf;
    iov.iov_len = sizeof(*cf);
    (void)memset(&msg, 0, sizeof(msg));
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = ctrl;
    msg.msg_controllen = sizeof(ctrl);
    const ssize_t n = recvmsg(a->fd, &msg, MSG_DONTWAIT);
    *err = (n < 0) ? errno : 0;
    if (n >= 0) {
        note_drops(a, &msg);
    }
    return n;
}

/* One frame read from the socket: into the receiver; a cycle it closes is stepped and answered. */
static void on_frame(app_t *a, const struct canfd_frame *cf, ssize_t n)
{
    if ((n != (ssize_t)CAN_MTU) && (n != (ssize_t)CANFD_MTU)) {
        a->st.bad_reads++;
        return;
    }
    const size_t len = (cf->len <= CANFD_MAX_DLEN) ? cf->len : (size_t)CANFD_MAX_DLEN;
    const thmb_can_reason_t r = thmb_daemon_frame(&a->d, cf->can_id, cf->data, len, &a->ans);
    if (a->ans.valid) {
        send_answer(a);
    }
    if ((r == THMB_CAN_ACCEPTED) && (thmb_rx_kind_of(&a->d.rx, cf->can_id) == THMB_RX_SYNC)) {
        a->deadline = now_ns() + a->wait_ns; /* the wait bound of the cycle this SYNC opened */
    }
}

/* A socket error (err: errno of the failed call): counted; false once they persist. */
static bool on_socket_error(app_t *a, const char *what, int err)
{
    a->st.socket_errors++;
    a->consecutive_errors++;
    if (!a->quiet) {
        diag("thmb-monitor: %s: %s\n", what, strerror(err));
    }
    error_pause();
    return a->consecutive_errors < SOCKET_ERRORS_FATAL;
}

typedef enum { READ_MORE, READ_DONE, READ_FATAL } read_t;

/* Reads and handles one message. READ_DONE when the queue is empty or after a (non-fatal) error. */
static read_t read_one(app_t *a)
{
    struct canfd_frame cf;
    int err = 0;
    (void)memset(&cf, 0, sizeof(cf));
    const ssize_t n = receive(a, &cf, &err);
    read_t r = READ_MORE;
    if (n >= 0) {
        a->consecutive_errors = 0U;
        on_frame(a, &cf, n);
    } else if ((err == EAGAIN) || (err == EWOULDBLOCK) || (err == EINTR)) {
        a->consecutive_errors = 0U;
        r = READ_DONE;
    } else {
        r = on_socket_error(a, "recvmsg", err) ? READ_DONE : READ_FATAL;
    }
    return r;
}

/* Reads every queued frame (at most DRAIN_MAX). Returns false on a persistent socket failure. */
static bool drain(app_t *a)
{
    read_t r = READ_MORE;
    for (uint32_t k = 0U; (k < DRAIN_MAX) && (r == READ_MORE); k++) {
        r = read_one(a);
    }
    return r != READ_FATAL;
}

/* How long the next wait may be [ns]: until the open cycle's deadline, the next heartbeat, or 100 ms. */
static int64_t next_timeout(const app_t *a, int64_t now)
{
    int64_t timeout = IDLE_WAKE_NS;
    if (thmb_rx_is_open(&a->d.rx)) {
        timeout = a->deadline - now;
    }
    if ((a->hb_ns > 0) && ((a->next_hb - now) < timeout)) {
        timeout = a->next_hb - now;
    }
    return (timeout < 0) ? 0 : timeout;
}

/* What ppoll() reported for the socket. Returns EXIT_CLEAN, or EXIT_SOCKET on a persistent failure. */
static int on_poll(app_t *a, short revents)
{
    const unsigned int ev = (unsigned int)(unsigned short)revents;
    const unsigned int bad = (unsigned int)POLLERR | (unsigned int)POLLHUP | (unsigned int)POLLNVAL;
    const bool readable = (ev & (unsigned int)POLLIN) != 0U;
    int rc = EXIT_CLEAN;
    if ((!readable) && ((ev & bad) != 0U)) {
        a->consecutive_errors++;
        a->st.socket_errors++;
        if (a->consecutive_errors >= SOCKET_ERRORS_FATAL) {
            rc = EXIT_SOCKET;
        } else {
            error_pause();
        }
    } else if (readable) {
        /* drained in bounded batches; a cycle opened by a SYNC in this batch starts its wait bound now */
        if (!drain(a)) {
            rc = EXIT_SOCKET;
        }
    } else {
        /* nothing to read */
    }
    if (rc != EXIT_CLEAN) {
        diag("thmb-monitor: socket failed persistently\n");
    }
    return rc;
}

/* Closes the open cycle when its wait bound has passed, and sends a heartbeat when one is due. */
static void on_time(app_t *a)
{
    if (thmb_rx_is_open(&a->d.rx) && (now_ns() >= a->deadline)) {
        if (thmb_daemon_expire(&a->d, &a->ans)) {
            send_answer(a);
        }
    }
    if ((a->hb_ns > 0) && (now_ns() >= a->next_hb)) {
        send_heartbeat(a, THMB_HB_OPERATIONAL);
        a->next_hb = now_ns() + a->hb_ns;
    }
}

/* One wait for the socket (signals unblocked only inside it) and what follows. EXIT_CLEAN to go on. */
static int serve_once(app_t *a, const sigset_t *waitmask)
{
    const struct timespec ts = ns_to_timespec(next_timeout(a, now_ns()));
    struct pollfd pfd = {a->fd, POLLIN, 0};
    const int pr = ppoll(&pfd, 1, &ts, waitmask);
    const int err = (pr < 0) ? errno : 0;
    int rc = EXIT_CLEAN;
    if ((pr < 0) && (err != EINTR)) {
        diag("thmb-monitor: ppoll: %s\n", strerror(err));
        rc = EXIT_SOCKET;
    } else if (pr > 0) {
        rc = on_poll(a, pfd.revents);
    } else {
        /* timeout, or a signal (EINTR) */
    }
    if (rc == EXIT_CLEAN) {
        on_time(a);
    }
    return rc;
}

/* SIGINT/SIGTERM set g_stop; they are blocked except inside ppoll() (*waitmask), so a stop request can never
 * be missed between two checks. SIGPIPE is ignored (a closed stdout is a failed write, reported). Returns
 * false if the kernel refused (it cannot for these valid, constant arguments). */
static bool install_signals(sigset_t *waitmask)
{
    struct sigaction sa;
    struct sigaction ign;
    sigset_t block;
    (void)memset(&sa, 0, sizeof(sa));
    (void)memset(&ign, 0, sizeof(ign));
    sa.sa_handler = on_signal;
    ign.sa_handler = SIG_IGN;
    int r = sigemptyset(&sa.sa_mask);
    if (r == 0) {
        r = sigemptyset(&ign.sa_mask);
    }
    if (r == 0) {
        r = sigaction(SIGINT, &sa, NULL);
    }
    if (r == 0) {
        r = sigaction(SIGTERM, &sa, NULL);
    }
    if (r == 0) {
        r = sigaction(SIGPIPE, &ign, NULL);
    }
    if (r == 0) {
        r = sigemptyset(&block);
    }
    if (r == 0) {
        r = sigaddset(&block, SIGINT);
    }
    if (r == 0) {
        r = sigaddset(&block, SIGTERM);
    }
    if (r == 0) {
        r = sigprocmask(SIG_BLOCK, &block, waitmask);
    }
    if (r == 0) {
        r = sigdelset(waitmask, SIGINT);
    }
    if (r == 0) {
        r = sigdelset(waitmask, SIGTERM);
    }
    return r == 0;
}

/* c in lower case (A-Z only: the reason names are upper-case ASCII identifiers). */
static char to_lower(char c)
{
    static const char upper[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZ";
    static const char lower[] = "abcdefghijklmnopqrstuvwxyz";
    char out = c;
    for (size_t i = 0U; i < (sizeof(upper) - 1U); i++) {
        if (upper[i] == c) {
            out = lower[i];
        }
    }
    return out;
}

/* The summary line of all counters (the harness parses its key=value pairs), on stdout. */
static void print_summary(const app_t *a)
{
    uint32_t c[THMB_CAN_REASONS];
    thmb_diag_t d;
    line_t l;
    (void)memset(c, 0, sizeof(c));
    (void)memset(&d, 0, sizeof(d));
    (void)memset(&l, 0, sizeof(l));
    const thmb_daemon_stats_t *ds = &a->d.st;
    (void)thmb_rx_get_counters(&a->d.rx, c); /* cannot fail: the receiver is initialised */
    (void)thmb_get_diag(&a->d.mon, &d);      /* cannot fail: the monitor is initialised */
    line_add(&l, "thmb-monitor: summary: cycles=%" PRIu64 " timed_out=%" PRIu64 " step_ok=%" PRIu64
             " step_cycle_repeat=%" PRIu64 " step_desired=%" PRIu64 " frames_in=%" PRIu64 " frames_out=%" PRIu64
             " emcy=%" PRIu64 " detections=%" PRIu32,
             ds->cycles, ds->timed_out, ds->step_status[THMB_OK], ds->step_status[THMB_ERR_CYCLE_REPEAT],
             ds->step_status[THMB_ERR_DESIRED], ds->frames_in, a->st.frames_out, a->st.emcy_out, d.detections);
    for (int r = 0; r < (int)THMB_CAN_REASONS; r++) {
        char name[32];
        const char *s = thmb_can_reason_name(r);
        size_t k = 0U;
        for (; (k < (sizeof(name) - 1U)) && (s[k] != '\0'); k++) {
            name[k] = to_lower(s[k]);
        }
        name[k] = '\0';
        line_add(&l, " %s=%" PRIu32, name, c[r]);
    }
    line_add(&l, " kernel_drops=%" PRIu64 " bad_reads=%" PRIu64 " tx_drops=%" PRIu64 " tx_range_errors=%" PRIu64
             " telemetry_skipped=%" PRIu64 " socket_errors=%" PRIu64 " cost_worst_ns=%" PRIu32 " overruns=%" PRIu32
             "\n",
             a->st.kernel_drops, a->st.bad_reads, a->st.tx_drops, ds->tx_range_errors, ds->tel_skipped,
             a->st.socket_errors, d.cost_worst, d.overruns);
    if (l.truncated) {
        diag("thmb-monitor: internal: the summary does not fit %u bytes\n", SUMMARY_MAX);
    }
    (void)write_stdout(l.text); /* a failure is reported on stderr by write_stdout(); the exit status stays */
}

/* The configuration: defaults, the --config file, --budget-ns. Returns EXIT_CLEAN or EXIT_CONFIG. */
static int load_config(const options_t *o, thmb_config_t *cfg)
{
    char err[ERR_MAX];
    thmb_config_default(cfg);
    if (thmb_config_table_check(err, sizeof(err)) != 0) {
        diag("thmb-monitor: internal: config reader %s\n", err);
        return EXIT_CONFIG;
    }
    if (o->config != NULL) {
        const int line = thmb_config_load(o->config, cfg, err, sizeof(err));
        if (line > 0) {
            diag("thmb-monitor: config %s:%d: %s\n", o->config, line, err);
        } else if (line < 0) {
            diag("thmb-monitor: config %s: %s\n", o->config, err);
        } else {
            /* read */
        }
        if (line != 0) {
            return EXIT_CONFIG;
        }
    }
    if (o->budget_given) {
        cfg->budget_cycles = (uint32_t)o->num[OPT_BUDGET_NS];
    }
    return EXIT_CLEAN;
}

/* Monitor, receiver and transmitter. Returns EXIT_CLEAN, EXIT_CONFIG or EXIT_USAGE (after a message). */
static int init_app(app_t *a, const options_t *o, thmb_config_t *cfg)
{
    const int rc = load_config(o, cfg);
    if (rc != EXIT_CLEAN) {
        return rc;
    }
    thmb_cfg_report_t rep;
    const thmb_status_t ist = thmb_init_report(&a->d.mon, cfg, &rep);
    if (ist != THMB_OK) {
        char msg[ERR_MAX];
        (void)thmb_cfg_report_format(&rep, msg, sizeof(msg));
        diag("thmb-monitor: %s\n", msg);
        diag("thmb-monitor: thmb_init refused the configuration: %s (%d)\n", thmb_status_name((int)ist), (int)ist);
        return EXIT_CONFIG;
    }
    if (thmb_daemon_start(&a->d, (uint8_t)o->num[OPT_NODE], (uint32_t)o->num[OPT_TELEMETRY_EVERY], now_ns) !=
        THMB_OK) {
        diag("thmb-monitor: bad node %lu\n", o->num[OPT_NODE]);
        return EXIT_USAGE;
    }
    a->quiet = o->quiet;
    a->wait_ns = (int64_t)o->num[OPT_WAIT_US] * NS_PER_US;
    a->hb_ns = (int64_t)o->num[OPT_HEARTBEAT_MS] * NS_PER_MS;
    return EXIT_CLEAN;
}

/* The daemon: set-up, the cycle loop until SIGINT/SIGTERM (or a persistent socket failure), shutdown. */
static int run(app_t *a, const options_t *o)
{
    thmb_config_t cfg;
    int rc = init_app(a, o, &cfg);
    if (rc != EXIT_CLEAN) {
        return rc;
    }
    sigset_t waitmask;
    (void)memset(&waitmask, 0, sizeof(waitmask));
    if (!install_signals(&waitmask)) {
        const int err = errno;
        diag("thmb-monitor: signal set-up: %s\n", strerror(err));
    }
    a->fd = open_socket(o->iface, o->num[OPT_NODE]);
    if (a->fd < 0) {
        return EXIT_SOCKET;
    }
    send_heartbeat(a, THMB_HB_BOOTUP);
    diag("thmb-monitor: ready on %s node %lu (wait %lu us, budget %" PRIu32 " ns, mode %u)\n", o->iface,
         o->num[OPT_NODE], o->num[OPT_WAIT_US], cfg.budget_cycles, (unsigned)cfg.mode);
    a->next_hb = now_ns() + a->hb_ns;
    while ((g_stop == 0) && (rc == EXIT_CLEAN)) {
        rc = serve_once(a, &waitmask);
    }
    send_heartbeat(a, THMB_HB_STOPPED);
    print_summary(a);
    (void)close(a->fd); /* at exit: a socket has nothing to flush, and the exit status is already decided */
    return rc;
}

int main(int argc, char **argv)
{
    static app_t app; /* thmb_t and the buffers are static, as on a target */
    static const char usage_text[] =
        "usage: thmb-monitor --can IFACE [--config FILE] [--node N] [--wait-us N] [--budget-ns N]\n"
        "                    [--heartbeat-ms N] [--telemetry-every N] [--quiet]\n"
        "exit status: 0 clean shutdown, 2 usage, 3 configuration error, 4 socket error\n";
    options_t o;
    const args_t args = parse_args(argc, argv, &o);
    int rc = EXIT_CLEAN;
    if (args == ARGS_HELP) {
        (void)write_stdout(usage_text); /* a failure is reported by write_stdout(); --help still exits 0 */
    } else if (args == ARGS_BAD) {
        diag("%s", usage_text);
        rc = EXIT_USAGE;
    } else {
        rc = run(&app, &o);
    }
    return rc;
}
