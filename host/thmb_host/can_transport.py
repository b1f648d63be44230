"""The monitor over CAN FD: a python-can transport behind the test bed's Transport interface.

    from thmb_host.can_transport import CanTransport
    from thmb_host.runner import run_scenario
    with CanTransport("vcan0", log="out/run/can.log") as tp:       # spawns build/host/thmb-monitor
        res = run_scenario(load_scenario("paper-encoder-fault"), transport=tp)

Every scenario and campaign runs over the bus unchanged, for any robot (``robot=``: its DBC and its thmb-monitor):
per cycle the transport sends SYNC, Desired (and, above 4 joints, Desired2), Encoder and Tacho (docs/frames.md) and
waits (bounded) for the Status and the NJ Telemetry frames of that cycle, which carry every field of thmb_output_t bit for bit, so the run's report equals the in-process one.

Modes
  lockstep  send cycle k, wait for its answer, send cycle k+1: exact cycle accounting (default). The spawned
            monitor's wait bound defaults to LOCKSTEP_WAIT_US (5 s): a cycle closes when its frames are in, never
            early because the harness (or a guest's vCPU) was slow; the harness waits that bound plus timeout_s.
  paced     as lockstep, but cycle k is sent at t0 + k * period (default: the config's dt_s, 1 kHz): the
            timing mode. The monitor keeps its real-time wait bound (thmb-monitor's default, 800 us): a cycle
            whose frames come later is closed by it (timed out, counted). A cycle whose answer comes after its
            slot makes the next one late (counted).

A timed-out cycle (Status TimedOut = 1: closed by the wait bound or the next SYNC before all its frames were in)
is counted (``timed_out_cycles()``); response times are taken over complete cycles only.

Timing: the bus is opened with receive_own_messages, so the harness's own frames come back with kernel
timestamps (SO_TIMESTAMPNS) on the same socket as the monitor's answers; ``timing()`` reports the response
time (Status k - last input frame k) and ``detection_latency()`` the latency from the first frame that
carries a faulty sample to the Status / EMCY flagging it, in cycles and microseconds (p50/p99/max).

Logging: every frame seen on the socket (both directions, junk included) goes to each ``log`` file through
python-can's writers: ``.log`` (candump format, replayable with canplayer and ``thmb-harness replay``),
``.blf``, ``.asc``, ...

The monitor: ``spawn=True`` (default) starts ``thmb-monitor --can CHANNEL --config <the config as TOML>``
and waits for its boot-up heartbeat; ``spawn=False`` talks to a monitor that is already on the bus (a real
target: same commands, another channel; docs/hil.md). ``InProcessCanMonitor`` runs the C receive/step/
transmit path (libthmb.so) in a thread on a python-can ``virtual`` bus: the whole protocol without a kernel.
"""
from __future__ import annotations

import ctypes as C
import errno
import math
import os
import signal
import struct
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np

from . import frames as F
from .transport import OUTPUT_DTYPE, MonitorInput, MonitorOutput, Transport, TransportError

REPO = Path(__file__).resolve().parents[2]
NJ = 3
MODES = {"box": 0, "paper-l2": 1, "fixed": 2}
#: thmb-monitor --wait-us in lock-step runs and replays: long enough that no cycle is closed before its frames
#: are in (the lock-step harness sends all of them; under TCG a vCPU can stall for tens of ms)
LOCKSTEP_WAIT_US = 5_000_000


def default_monitor_path(robot: str | None = None) -> Path:
    """thmb-monitor built for ``robot`` (default: puma560): $THMB_MONITOR for the default robot, else
    build/host/thmb-monitor; for another robot $THMB_MONITOR_<ROBOT> (upper case, '-' as '_'), else
    build/<robot>/host/thmb-monitor (what `make ROBOT=<robot> thmb-monitor` builds)."""
    if robot in (None, F.DEFAULT_ROBOT):
        env = os.environ.get("THMB_MONITOR")
        return Path(env) if env else REPO / "build" / "host" / "thmb-monitor"
    env = os.environ.get("THMB_MONITOR_" + robot.upper().replace("-", "_"))
    return Path(env) if env else REPO / "build" / robot / "host" / "thmb-monitor"


# ---------------------------------------------------------------------------------------------------- config file
def config_toml(cfg: dict) -> str:
    """A monitor config dict (thmb_config_t field names) as the `[monitor]` TOML table thmb-monitor reads.
    Floats are written with repr() (shortest round-trip), so the daemon parses the very same doubles and
    rounds them to float like ctypes does."""
    lines = ["# written by thmb_host.can_transport: the monitor configuration of this run", "[monitor]"]
    for k, v in cfg.items():
        if k == "mode" and isinstance(v, str):
            lines.append(f'mode = "{v}"')
        elif isinstance(v, (bool, np.bool_)):
            lines.append(f"{k} = {'true' if v else 'false'}")
        elif isinstance(v, (list, tuple, np.ndarray)):
            lines.append(f"{k} = [{', '.join(_num(x) for x in v)}]")
        else:
            lines.append(f"{k} = {_num(v)}")
    return "\n".join(lines) + "\n"


def _num(x) -> str:
    if isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_)):
        return str(int(x))
    f = float(x)
    if math.isnan(f):
        return "nan"
    if math.isinf(f):
        return "inf" if f > 0 else "-inf"
    return repr(f)


def parse_summary(text: str) -> dict:
    """The key=value pairs of thmb-monitor's summary line."""
    for line in reversed(text.splitlines()):
        if "summary:" in line:
            out = {}
            for tok in line.split("summary:", 1)[1].split():
                k, _, v = tok.partition("=")
                out[k] = int(v) if v.lstrip("-").isdigit() else v
            return out
    return {}


# ---------------------------------------------------------------------------------------------------- the process
class MonitorProcess:
    """thmb-monitor as a child process; stdout/stderr go to files (never a blocking pipe)."""

    def __init__(self, channel: str, config: dict | None, node: int = 1, wait_us: int | None = None,
                 exe: str | os.PathLike | None = None, workdir: str | os.PathLike | None = None,
                 extra_args=(), heartbeat_ms: int = 100, env: dict | None = None, robot: str | None = None):
        self.exe = Path(exe) if exe else default_monitor_path(robot)
        if not self.exe.exists():
            make = "make thmb-monitor" if robot in (None, F.DEFAULT_ROBOT) else f"make ROBOT={robot} thmb-monitor"
            raise TransportError(f"{self.exe} not found: run `{make}` (or set THMB_MONITOR)")
        self._tmp = None
        if workdir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="thmb-monitor-")
            workdir = self._tmp.name
        self.dir = Path(workdir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.args = [str(self.exe), "--can", channel, "--node", str(node), "--quiet",
                     "--heartbeat-ms", str(heartbeat_ms)]
        if config is not None:
            cfg_path = self.dir / "monitor.toml"
            cfg_path.write_text(config_toml(config))
            self.args += ["--config", str(cfg_path)]
        if wait_us is not None:
            self.args += ["--wait-us", str(int(wait_us))]
        self.args += list(extra_args)
        self.proc: subprocess.Popen | None = None
        self.returncode: int | None = None
        self.summary: dict = {}
        self.env = env                   # environment of the child (default: ours)

    def start(self) -> None:
        self._out = open(self.dir / "monitor.stdout", "wb")
        self._err = open(self.dir / "monitor.stderr", "wb")
        self.proc = subprocess.Popen(self.args, stdout=self._out, stderr=self._err, stdin=subprocess.DEVNULL,
                                     env=self.env)

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stderr_text(self) -> str:
        try:
            return (self.dir / "monitor.stderr").read_text(errors="replace")
        except OSError:
            return ""

    def stop(self, timeout_s: float = 15.0) -> int:
        """SIGTERM, wait; returns the exit status (and parses the summary)."""
        if self.proc is None:
            return 0
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.returncode = self.proc.returncode
        self._out.close()
        self._err.close()
        self.summary = parse_summary((self.dir / "monitor.stdout").read_text(errors="replace"))
        return self.returncode


def _big_rcvbuf(bus, size: int = 8 << 20) -> None:
    """A large receive queue for a socketcan bus (it also gets our own frames back: bursts of injected traffic
    would otherwise overflow it and drop the monitor's answers). SO_RCVBUFFORCE needs CAP_NET_ADMIN."""
    import socket

    sock = getattr(bus, "socket", None)
    if sock is None:
        return
    try:
        sock.setsockopt(socket.SOL_SOCKET, 33, size)           # SO_RCVBUFFORCE
    except OSError:
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size)
        except OSError:
            pass


def bus_error(e: Exception, interface: str, channel: str) -> str:
    """A one-line explanation of a bus that would not open: what is missing and how to get it."""
    err = getattr(e, "errno", None) or getattr(getattr(e, "__cause__", None), "errno", None)
    text = str(e)
    if err == errno.EAFNOSUPPORT or "Address family not supported" in text:
        return (f"this kernel has no SocketCAN ({interface}:{channel}: AF_CAN, {text}). Run the command in the "
                "virtme-ng guest, which has vcan0: tools/vng_run.sh -- .venv/bin/thmb-harness ... (docs/hil.md, "
                "\"The guest\"); `make hil` does so. A recorded log replays without any bus: thmb-harness replay "
                "--in-process LOG")
    if err == errno.ENODEV or "No such device" in text:
        return (f"no CAN interface {channel!r} ({text}): create it (sudo modprobe vcan; sudo ip link add dev "
                f"{channel} type vcan; sudo ip link set {channel} mtu 72 up; docs/hil.md), or run in the "
                "virtme-ng guest: tools/vng_run.sh -- ...")
    return f"CAN bus {interface}:{channel}: {text}"


# ---------------------------------------------------------------------------------------------------- the link
@dataclass
class Answer:
    """What the monitor sent for one cycle."""

    cycle: int
    status: dict | None = None
    tel: list = field(default_factory=lambda: [None] * NJ)
    emcy: list = field(default_factory=list)
    t_status: float | None = None
    counters: dict | None = None    # receive counters (running totals) after this cycle

    def complete(self) -> bool:
        return self.status is not None and all(t is not None for t in self.tel)


class CanLink:
    """The harness end of the bus: send frames, collect the monitor's answers, log everything, timestamps.

    Low-level API for tests (bad traffic): ``send(id, data)``, ``send_cycle(inp)``, ``wait_answer(k)``,
    ``collect(seconds)``. Answers are indexed by cycle; every EMCY is kept in ``emcys``."""

    def __init__(self, channel: str = "vcan0", node: int = 1, interface: str = "socketcan", bus=None,
                 log=None, fd: bool = True, robot: str | None = None):
        self.fs = F.FrameSet(node, robot=robot)
        self.node = node
        self.channel = channel
        self._own_bus = bus is None
        if bus is None:
            # SYNC, and every identifier of this node: node bits = node, or node + 0x40 (joints 4..6's Telemetry)
            low = sorted({i & F.NODE_MASK for n, i in self.fs.id.items() if n != "Sync"})
            filters = [{"can_id": F.SYNC_ID, "can_mask": 0x7FF, "extended": False},
                       *({"can_id": b, "can_mask": F.NODE_MASK, "extended": False} for b in low)]
            kw = dict(interface=interface, channel=channel, receive_own_messages=True)
            if interface == "socketcan":
                kw.update(fd=fd, can_filters=filters)
            try:
                bus = can.Bus(**kw)
            except (OSError, can.CanError) as e:
                raise TransportError(bus_error(e, interface, channel)) from None
            _big_rcvbuf(bus)
        self.bus = bus
        self._raw_ok = interface == "socketcan" and fd
        self.writers = []
        for p in ([log] if isinstance(log, (str, os.PathLike)) else (log or [])):
            Path(p).parent.mkdir(parents=True, exist_ok=True)
            self.writers.append(can.Logger(str(p)))
        self.monitor_ids = {self.fs.id[n]: n for n in self.fs.monitor_names}
        self.harness_ids = {self.fs.id[n]: n for n in self.fs.harness_names}
        self.answers: dict[int, Answer] = {}
        self.emcys: list[dict] = []
        self.heartbeats: list[dict] = []
        self.own_ts: dict[tuple[int, int], float] = {}   # (cycle, can_id) -> kernel timestamp of our frame
        self.e2e = {i: F.E2EReceiver() for i in self.monitor_ids}
        self._tel_target: dict[int, Answer] = {}           # cycle & 0xFFFF -> the Answer its Status opened
        self.orphan_telemetry = 0
        self.rx_totals = F.CounterUnwrap()
        self.e2e_errors: dict[str, int] = {}
        self.frames_sent = 0
        self.enobufs = 0
        # Every frame we sent, until its echo comes back on our socket: python-can's is_rx is False for every
        # frame on vcan, so this is how an echo is told from a frame of someone else (the monitor) -- also for
        # junk injected under a monitor identifier. The logs then carry the true direction (T ours, R theirs).
        self._own: dict[tuple[int, bytes], int] = {}
        self.frames_seen = 0
        self.closed = False

    # -------------------------------------------------------------------------------------------- sending
    def note_own(self, can_id: int, data: bytes) -> None:
        """Remembers a frame we send, so that its echo is recognised (see _handle)."""
        key = (int(can_id), bytes(data))
        self._own[key] = self._own.get(key, 0) + 1

    def _is_own(self, msg: can.Message) -> bool:
        key = (msg.arbitration_id, bytes(msg.data))
        n = self._own.get(key, 0)
        if n == 0:
            return False
        if n == 1:
            del self._own[key]
        else:
            self._own[key] = n - 1
        return True

    def send(self, can_id: int, data: bytes, fd: bool = True) -> None:
        self.note_own(can_id, data)
        sock = getattr(self.bus, "socket", None) if self._raw_ok else None
        if sock is not None:
            # socketcan: write the struct can(fd)_frame to python-can's own socket; the same kernel path as
            # bus.send() without its per-call Python overhead (~10x cheaper under TCG, which matters at 1 kHz)
            n = len(data)
            frame = (struct.pack("=IBB2x64s", int(can_id), n, 0x01, bytes(data)) if fd else
                     struct.pack("=IB3x8s", int(can_id), n, bytes(data)))
            for attempt in range(200):
                try:
                    sock.send(frame)
                    self.frames_sent += 1
                    return
                except OSError as e:
                    if e.errno not in (errno.ENOBUFS, errno.EAGAIN):
                        raise TransportError(f"send 0x{can_id:03X}: {e}") from None
                    self.enobufs += 1
                    time.sleep(0.0005 * (attempt + 1))
            raise TransportError(f"send 0x{can_id:03X}: ENOBUFS persisted")
        msg = can.Message(arbitration_id=int(can_id), data=bytes(data), is_extended_id=False, is_fd=fd,
                          bitrate_switch=fd)
        for attempt in range(200):
            try:
                self.bus.send(msg)
                self.frames_sent += 1
                return
            except can.CanOperationError as e:
                if getattr(e, "error_code", None) not in (105, 11) and "No buffer space" not in str(e):
                    raise
                self.enobufs += 1
                time.sleep(0.0005 * (attempt + 1))
        raise TransportError(f"send 0x{can_id:03X}: ENOBUFS persisted")

    def send_raw(self, msg: can.Message) -> None:
        self.note_own(msg.arbitration_id, bytes(msg.data))
        for attempt in range(200):
            try:
                self.bus.send(msg)
                self.frames_sent += 1
                return
            except can.CanOperationError as e:
                if "No buffer space" not in str(e) and getattr(e, "error_code", None) not in (105, 11):
                    raise
                self.enobufs += 1
                time.sleep(0.0005 * (attempt + 1))
        raise TransportError("send: ENOBUFS persisted")

    def send_cycle(self, inp, skip=(), counter: int | None = None) -> None:
        """SYNC, Desired (and Desired2), Encoder, Tacho of one MonitorInput (names in ``skip`` are not sent)."""
        for (cid, data), name in zip(self.fs.harness_frames(inp, counter), self.fs.harness_names):
            if name not in skip:
                self.send(cid, data)

    # -------------------------------------------------------------------------------------------- receiving
    def _handle(self, msg: can.Message) -> None:
        self.frames_seen += 1
        own = self._is_own(msg)
        msg.is_rx = not own
        for w in self.writers:
            w.on_message_received(msg)
        cid = msg.arbitration_id
        if own:
            if cid in self.harness_ids and len(msg.data) >= 6 and not msg.is_extended_id:
                cyc = int.from_bytes(bytes(msg.data[2:6]), "little")
                self.own_ts[(cyc, cid)] = msg.timestamp
            return
        if msg.is_error_frame or msg.is_extended_id:
            return
        name = self.monitor_ids.get(cid)
        if name is None:
            return
        data = bytes(msg.data)
        cls = self.e2e[cid].check(data, self.fs.length[name], cid, self.fs.offset[name])
        if cls != "OK":
            self.e2e_errors[cls] = self.e2e_errors.get(cls, 0) + 1
            if cls in ("CRC_ERROR", "LENGTH_ERROR"):
                return
        sig = self.fs.decode(name, data, check_e2e=False)
        if name == "Status":
            cyc = int(sig["Cycle"])
            a = Answer(cyc, tel=[None] * self.fs.nj)   # a repeated cycle (restarted harness) gets a fresh answer
            self.answers[cyc] = a
            a.status = sig
            a.t_status = msg.timestamp
            a.counters = self.rx_totals.update(sig)
            self._tel_target[cyc & 0xFFFF] = a
        elif name in self.fs.telemetry:
            # Telemetry carries the low 16 bits of the cycle; it follows the Status of its cycle.
            a = self._tel_target.get(int(sig["CycleLow"]))
            if a is None:
                self.orphan_telemetry += 1
            else:
                a.tel[self.fs.telemetry.index(name)] = sig
        elif name == "Emcy":
            e = dict(sig)
            e["t"] = msg.timestamp
            e["index"] = len(self.emcys)
            self.emcys.append(e)
        elif name == "Heartbeat":
            self.heartbeats.append({"state": int(sig["State"]), "t": msg.timestamp})

    def poll(self, timeout: float) -> bool:
        """Handles at most one received frame (waiting up to timeout). False when nothing came."""
        msg = self.bus.recv(timeout=max(0.0, timeout))
        if msg is None:
            return False
        self._handle(msg)
        return True

    def wait_answer(self, cycle: int, timeout_s: float) -> Answer | None:
        """Waits until Status and the NJ Telemetry frames of ``cycle`` are in (None on timeout)."""
        end = time.monotonic() + timeout_s
        a = self.answers.get(cycle)
        while a is None or not a.complete():
            rem = end - time.monotonic()
            if rem <= 0:
                return None
            self.poll(min(rem, 0.05))
            a = self.answers.get(cycle)
        return a

    def wait_heartbeat(self, state: int, timeout_s: float, alive=lambda: True) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if any(h["state"] == state for h in self.heartbeats):
                return True
            if not alive():
                return False
            self.poll(0.05)
        return False

    def collect(self, seconds: float) -> None:
        """Receives for ``seconds`` (late answers, EMCYs)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.poll(end - time.monotonic())

    def drain(self, quiet_s: float = 0.05, max_s: float = 5.0) -> None:
        """Receives until the bus was quiet for quiet_s (at most max_s)."""
        end = time.monotonic() + max_s
        while time.monotonic() < end and self.poll(quiet_s):
            pass

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for w in self.writers:
            w.stop()
        if self._own_bus:
            self.bus.shutdown()


# ---------------------------------------------------------------------------------------------------- transport
def _stats_us(x) -> dict:
    a = np.asarray([v for v in x if v is not None and math.isfinite(v)], dtype=float) * 1e6
    if a.size == 0:
        return {"n": 0, "p50_us": None, "p99_us": None, "max_us": None, "min_us": None}
    return {"n": int(a.size), "p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)),
            "max_us": float(a.max()), "mean_us": float(a.mean()), "min_us": float(a.min())}


class CanTransport(Transport):
    """Transport over CAN FD (socketcan by default). See the module docstring."""

    name = "can"

    def __init__(self, channel: str = "vcan0", *, interface: str = "socketcan", node: int = 1, spawn: bool = True,
                 monitor_exe=None, wait_us: int | None = None, mode: str = "lockstep", period_s: float | None = None,
                 timeout_s: float = 5.0, boot_timeout_s: float = 30.0, log=None, workdir=None, bus=None,
                 monitor_args=(), monitor_env: dict | None = None, robot: str | None = None):
        if mode not in ("lockstep", "paced"):
            raise ValueError(f"mode must be lockstep or paced, got {mode!r}")
        if wait_us is None and mode == "lockstep":
            wait_us = LOCKSTEP_WAIT_US
        self.channel, self.interface, self.node = channel, interface, node
        self.spawn, self.monitor_exe, self.wait_us = spawn, monitor_exe, wait_us
        # the bound on one wait for an answer: the monitor's wait bound (when known) plus timeout_s
        if wait_us is not None:
            timeout_s = timeout_s + wait_us * 1e-6
        self.mode, self.period_s, self.timeout_s, self.boot_timeout_s = mode, period_s, timeout_s, boot_timeout_s
        self.log, self.workdir, self._bus, self.monitor_args = log, workdir, bus, monitor_args
        self.monitor_env = monitor_env
        self.robot = robot
        self.link: CanLink | None = None
        self.proc: MonitorProcess | None = None
        self.config: dict | None = None
        self.cycles: list[int] = []
        self.late_slots = 0
        self.monitor_summary: dict = {}
        self.monitor_returncode: int | None = None

    # -------------------------------------------------------------------------------------------- lifecycle
    def start(self, monitor_config: dict) -> None:
        self.config = dict(monitor_config)
        try:
            self.link = CanLink(self.channel, self.node, self.interface, bus=self._bus, log=self.log, robot=self.robot)
        except (OSError, can.CanError) as e:
            raise TransportError(bus_error(e, self.interface, self.channel)) from None
        if self.spawn:
            self.proc = MonitorProcess(self.channel, self.config, self.node, self.wait_us, self.monitor_exe,
                                       self.workdir, self.monitor_args, env=self.monitor_env, robot=self.robot)
            self.proc.start()
            if not self.link.wait_heartbeat(F.HB_BOOTUP, self.boot_timeout_s, self.proc.alive):
                rc = self.proc.stop()
                self.link.close()
                raise TransportError(f"thmb-monitor did not come up (exit {rc}): {self.proc.stderr_text().strip()}")
        dt = float(self.config.get("dt_s", 1e-3))
        self.period = self.period_s if self.period_s is not None else dt
        self.t0 = None

    def close(self) -> None:
        if self.link is not None and not self.link.closed:
            try:
                self.link.drain(0.02, 1.0)
            except (can.CanError, OSError):
                pass
        if self.proc is not None:
            self.monitor_returncode = self.proc.stop()
            self.monitor_summary = self.proc.summary
            self.proc = None
        if self.link is not None:
            self.link.close()

    # -------------------------------------------------------------------------------------------- steps
    def _send_inputs(self, cycle: int, q_des, qd_des, qdd_des, q_enc, qd_tach, enc_valid, tach_valid) -> None:
        if self.link is None:
            raise TransportError("transport not started")
        if self.mode == "paced":
            now = time.perf_counter()
            if self.t0 is None:
                self.t0 = now - len(self.cycles) * self.period
            slot = self.t0 + len(self.cycles) * self.period
            if now > slot + self.period:
                self.late_slots += 1
            while time.perf_counter() < slot:
                pass
        fs, k = self.link.fs, int(cycle)
        c = k % F.COUNTER_MOD
        ids = fs.id
        self.link.send(ids["Sync"], fs.sync(k, c))
        for name in fs.desired_frames:
            self.link.send(ids[name], fs.desired(k, c, q_des, qd_des, qdd_des, strict=False, frame=name))
        self.link.send(ids["Encoder"], fs.encoder(k, c, q_enc, enc_valid, strict=False))
        self.link.send(ids["Tacho"], fs.tacho(k, c, qd_tach, tach_valid, strict=False))
        self.cycles.append(k)

    def _answer(self, cycle: int) -> Answer:
        a = self.link.wait_answer(int(cycle) & 0xFFFFFFFF, self.timeout_s)
        if a is None:
            alive = self.proc.alive() if self.proc is not None else True
            raise TransportError(f"no answer from the monitor for cycle {cycle} within {self.timeout_s} s"
                                 f"{'' if alive else ' (thmb-monitor exited)'}")
        return a

    def step(self, inp: MonitorInput) -> MonitorOutput:
        self._send_inputs(inp.cycle, inp.q_des, inp.qd_des, inp.qdd_des, inp.q_enc, inp.qd_tach, inp.enc_valid,
                          inp.tach_valid)
        a = self._answer(inp.cycle)
        return self.link.fs.output(a.status, a.tel)

    def step_record(self, in_rec, out_rec) -> int:
        self._send_inputs(int(in_rec["cycle"]), in_rec["q_des"], in_rec["qd_des"], in_rec["qdd_des"],
                          in_rec["q_enc"], in_rec["qd_tach"], in_rec["enc_valid"], in_rec["tach_valid"])
        a = self._answer(int(in_rec["cycle"]))
        return self.link.fs.fill_record(a.status, a.tel, out_rec)

    # -------------------------------------------------------------------------------------------- figures
    def timed_out_cycles(self) -> list[int]:
        """Cycles the monitor closed before all their frames were in (Status TimedOut = 1)."""
        L = self.link
        out = []
        for k in self.cycles:
            a = L.answers.get(k & 0xFFFFFFFF)
            if a is not None and a.status is not None and a.status["TimedOut"]:
                out.append(k)
        return out

    def timing(self) -> dict:
        """Response time per complete cycle: Status k minus the last input frame (Tacho) of k, from the frames'
        kernel timestamps. A timed-out cycle's Status answers inputs that were not all in, so it is left out
        (its 'response' would be meaningless, even negative) and counted in ``timed_out``."""
        L = self.link
        tid, sid = L.fs.id["Tacho"], L.fs.id["Sync"]
        resp, cyc = [], []
        timed_out = set(self.timed_out_cycles())
        for k in self.cycles:
            a = L.answers.get(k & 0xFFFFFFFF)
            if a is None or a.t_status is None or k in timed_out:
                continue
            t_in = L.own_ts.get((k & 0xFFFFFFFF, tid))
            t_sync = L.own_ts.get((k & 0xFFFFFFFF, sid))
            if t_in is not None:
                resp.append(a.t_status - t_in)
            if t_sync is not None:
                cyc.append(a.t_status - t_sync)
        # response: Status k - the last input frame of k; cycle: Status k - SYNC k; complete cycles only
        out = {"mode": self.mode, "cycles": len(self.cycles), "timed_out": len(timed_out),
               "timed_out_first": sorted(timed_out)[:20], "complete": len(self.cycles) - len(timed_out),
               "response": _stats_us(resp), "cycle": _stats_us(cyc), "late_slots": self.late_slots,
               "wait_us": self.wait_us if self.spawn else None, "spawned": self.spawn}
        if len(self.cycles) > 1:
            sid = L.fs.id["Sync"]
            ts = [L.own_ts.get((k & 0xFFFFFFFF, sid)) for k in self.cycles]
            ts = [t for t in ts if t is not None]
            if len(ts) > 1:
                out["sync_period"] = _stats_us(np.diff(ts))
        return out

    def detection_latency(self, onset_cycle: int, joint: int, sensor: str) -> dict:
        """From the first frame carrying a faulty sample (the Encoder/Tacho frame of onset_cycle) to the
        first Status whose isolation of ``joint`` (1..NJ) is not NONE, and to the first EMCY of that joint."""
        L = self.link
        fid = L.fs.id["Encoder" if sensor == "encoder" else "Tacho"]
        t0 = L.own_ts.get((onset_cycle, fid))
        res = {"onset_cycle": onset_cycle, "joint": joint, "sensor": sensor, "detected_cycle": None,
               "latency_cycles": None, "status_us": None, "emcy_us": None, "emcy_code": None}
        for k in sorted(c for c in L.answers if c >= onset_cycle):
            st = L.answers[k].status
            if st is not None and st[f"Isolation{joint}"] != 0:
                res["detected_cycle"] = k
                res["latency_cycles"] = k - onset_cycle
                if t0 is not None and L.answers[k].t_status is not None:
                    res["status_us"] = (L.answers[k].t_status - t0) * 1e6
                break
        for e in L.emcys:
            if e["Joint"] == joint and e["ErrorCode"] != 0 and (t0 is None or e["t"] >= t0):
                res["emcy_code"] = int(e["ErrorCode"])
                res["emcy_cycle_low"] = int(e["CycleLow"])
                if t0 is not None:
                    res["emcy_us"] = (e["t"] - t0) * 1e6
                break
        return res

    def diag(self) -> dict:
        """Receive counters of the last Status, frame counts, E2E errors seen by the harness, timing."""
        L = self.link
        d = {"transport": "can", "channel": self.channel, "node": self.node, "mode": self.mode}
        if L is not None:
            last = max((a for a in L.answers.values() if a.status is not None), key=lambda a: a.cycle, default=None)
            if last is not None:
                d["rx_counters"] = dict(L.rx_totals.total)
            d.update(frames_sent=L.frames_sent, frames_seen=L.frames_seen, emcy=len(L.emcys),
                     harness_e2e_errors=dict(L.e2e_errors), enobufs=L.enobufs)
            d["timing"] = self.timing()
        return d


# ---------------------------------------------------------------------------------------------------- in-process
class CanPath:
    """What thmb-monitor does with each frame, without a socket: its kernel filter, then thmb_rx -> thmb_step ->
    thmb_note_cost -> thmb_tx_cycle, all C from libthmb.so, one call per frame (firmware/port/linux's on_frame and
    do_cycle). ``frame()`` and ``expire()`` return the frames the monitor sends in answer, [(can_id, bytes)].
    The step cost is noted as 0 ns (no wall clock here; CostLastNs/CostWorstNs are wall-clock signals)."""

    def __init__(self, config: dict, node: int = 1, robot: str | None = None):
        from . import _clib
        from . import firmware as fw

        b = _clib.binding(robot)
        self.L = b.L
        L = self.L
        for name, args, res in (("thmb_rx_init", [C.c_void_p, C.c_uint8], C.c_int),
                                ("thmb_tx_init", [C.c_void_p, C.c_uint8], C.c_int),
                                ("thmb_rx_frame", [C.c_void_p, C.c_uint32, C.c_char_p, C.c_size_t, C.c_void_p], C.c_int),
                                ("thmb_rx_expire", [C.c_void_p, C.c_void_p], C.c_bool),
                                ("thmb_rx_is_open", [C.c_void_p], C.c_bool),
                                ("thmb_rx_get_counters", [C.c_void_p, C.c_void_p], C.c_int),
                                ("thmb_tx_cycle", [C.c_void_p, C.c_int, C.c_void_p, C.c_void_p, C.c_void_p, C.c_void_p,
                                                   C.c_void_p, C.c_void_p], C.c_int),
                                ("thmb_tx_heartbeat", [C.c_void_p, C.c_uint8, C.c_void_p], C.c_int),
                                ("thmb_can_sizeof", [C.c_int], C.c_size_t)):
            fn = getattr(L, name)
            fn.argtypes, fn.restype = args, res
        cfg = fw.config_from_dict({k: (MODES[v] if k == "mode" and isinstance(v, str) else v) for k, v in config.items()},
                                  robot=robot)
        self.mon = fw.Monitor(cfg)
        self.rx = C.create_string_buffer(L.thmb_can_sizeof(0))
        self.tx = C.create_string_buffer(L.thmb_can_sizeof(1))
        rx_cycle = RxCycle if b.nj == _clib.NJ else _rx_cycle_type(b.Input)
        self.cyc = rx_cycle()
        if C.sizeof(rx_cycle) != L.thmb_can_sizeof(2) or C.sizeof(CanFrame) != L.thmb_can_sizeof(3):
            raise ImportError("thmb_rx_cycle_t / thmb_can_frame_t layout mismatch")
        if L.thmb_rx_init(self.rx, node) != 0 or L.thmb_tx_init(self.tx, node) != 0:
            raise TransportError("rx/tx init failed")
        self.node = node
        self.counters = (C.c_uint32 * len(F.REASONS))()
        self.frames = (CanFrame * (1 + 2 * b.nj))()    # THMB_TX_MAX_FRAMES: Status + NJ EMCY + NJ Telemetry
        self.cycles = 0
        self.timed_out = 0
        self.filtered = 0
        self.last_reason = None

    def accepts(self, can_id: int, extended: bool = False, remote: bool = False, error: bool = False) -> bool:
        """thmb-monitor's kernel filter: SYNC 0x080 and the 11-bit data frames of this node (id & 0x7F == node)."""
        ok = not (extended or remote or error) and (can_id == F.SYNC_ID or (can_id & F.NODE_MASK) == self.node)
        if not ok:
            self.filtered += 1
        return ok

    def _step(self) -> list:
        st = self.mon.step_input(self.cyc.inp)
        out = st.out
        self.mon.note_cost(0, out)
        d = self.mon.diag()
        self.L.thmb_rx_get_counters(self.rx, self.counters)
        n = C.c_uint32(0)
        self.L.thmb_tx_cycle(self.tx, st.status, C.byref(out), C.byref(self.cyc), self.counters, C.byref(d),
                             self.frames, C.byref(n))
        self.cycles += 1
        self.timed_out += 1 if self.cyc.timed_out else 0
        return [(int(self.frames[i].id), bytes(self.frames[i].data[:self.frames[i].len])) for i in range(n.value)]

    def frame(self, can_id: int, data: bytes) -> list:
        """One received frame (already through accepts()); the answer frames of a cycle it closed."""
        self.cyc.valid = False
        self.last_reason = self.L.thmb_rx_frame(self.rx, int(can_id), bytes(data), len(data), C.byref(self.cyc))
        return self._step() if self.cyc.valid else []

    def opened_cycle(self, can_id: int) -> bool:
        """The last frame was an accepted SYNC (it opened a cycle: the wait bound starts)."""
        return self.last_reason == 0 and can_id == F.SYNC_ID

    def is_open(self) -> bool:
        return bool(self.L.thmb_rx_is_open(self.rx))

    def expire(self) -> list:
        """The wait bound of the open cycle has passed: close it (timed out) and answer it."""
        self.cyc.valid = False
        if self.L.thmb_rx_expire(self.rx, C.byref(self.cyc)):
            return self._step()
        return []

    def heartbeat(self, state: int):
        f = CanFrame()
        if self.L.thmb_tx_heartbeat(self.tx, state, C.byref(f)) == 0:
            return int(f.id), bytes(f.data[:f.len])
        return None


class InProcessCanMonitor:
    """The monitor's CAN path (:class:`CanPath`: thmb_rx -> thmb_step -> thmb_tx, all C from libthmb.so) in a
    thread on a python-can bus (``virtual`` for host tests): the daemon's logic without sockets or a kernel."""

    def __init__(self, config: dict, channel: str = "thmb-virtual", node: int = 1, interface: str = "virtual",
                 wait_s: float = 0.5, robot: str | None = None):
        self.path = CanPath(config, node, robot)
        self.node, self.wait_s = node, wait_s
        self.bus = can.Bus(interface=interface, channel=channel, receive_own_messages=False)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name="thmb-can-monitor", daemon=True)

    @property
    def cycles(self) -> int:
        return self.path.cycles

    def start(self):
        self._send_hb(F.HB_BOOTUP)
        self.thread.start()
        return self

    def _send(self, frames) -> None:
        for cid, data in frames:
            self.bus.send(can.Message(arbitration_id=cid, data=data, is_fd=True, is_extended_id=False,
                                      bitrate_switch=True))

    def _send_hb(self, state: int) -> None:
        f = self.path.heartbeat(state)
        if f is not None:
            self.bus.send(can.Message(arbitration_id=f[0], data=f[1], is_fd=True, is_extended_id=False))

    def _run(self) -> None:
        deadline = None
        P = self.path
        while not self._stop.is_set():
            timeout = 0.05 if deadline is None else max(0.0, min(0.05, deadline - time.monotonic()))
            msg = self.bus.recv(timeout=timeout)
            if msg is not None and P.accepts(msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame,
                                             msg.is_error_frame):
                self._send(P.frame(msg.arbitration_id, bytes(msg.data)))
                if P.opened_cycle(msg.arbitration_id):
                    deadline = time.monotonic() + self.wait_s
            if deadline is not None and time.monotonic() >= deadline and P.is_open():
                self._send(P.expire())
                deadline = None

    def stop(self) -> None:
        self._stop.set()
        self.thread.join(timeout=5.0)
        self._send_hb(F.HB_STOPPED)
        self.bus.shutdown()


def _rx_cycle_type(inp=None):
    """thmb_rx_cycle_t around the Input structure ``inp`` (default: the default robot's)."""
    from . import _clib

    class _RxCycle(C.Structure):
        _fields_ = [("valid", C.c_bool), ("desired_ok", C.c_bool), ("timed_out", C.c_bool), ("missing", C.c_uint8),
                    ("inp", inp if inp is not None else _clib.Input)]
    return _RxCycle


class CanFrame(C.Structure):
    """thmb_can_frame_t."""

    _fields_ = [("id", C.c_uint32), ("len", C.c_uint8), ("data", C.c_uint8 * 64)]


RxCycle = _rx_cycle_type()
