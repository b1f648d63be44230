"""Replay a recorded CAN log against a monitor and reproduce the run's report.

    thmb-harness replay out/hil/paper/can.log [--report out/hil/paper/report.json] [--can vcan0]

A log written by :class:`~thmb_host.can_transport.CanTransport` (candump ``.log``, or any format python-can
reads) holds both directions. The replay walks it in order: every frame that the monitor did not send
(SYNC, Desired, Encoder, Tacho, and whatever junk was injected) is sent again, unchanged, to a fresh monitor;
at every Status frame of the recording it waits (bounded) until the replayed monitor has answered the same
cycle, so cycles close in the same order as in the original run. Then

1. the replayed answers are compared with the recorded ones signal by signal (Status, Telemetry and EMCY;
   ignoring the step-cost signals CostLastNs/CostWorstNs, which are wall-clock measurements);
2. with the run's ``report.json`` (default: next to the log), the report is rebuilt: the scenario stored in
   it is simulated again with a transport that checks that every monitor input equals the input frames of
   the log and returns the replayed monitor's answer, and the new report is compared with the recorded one
   (ignoring wall-clock fields: summary.wall_s/cycles_per_s/realtime_factor, tool.transport, diag).

Over a socket (:func:`replay`) the fresh thmb-monitor runs with the lock-step wait bound LOCKSTEP_WAIT_US (5 s)
unless told otherwise, so a cycle of a clean lock-step log closes when its frames are in, as in the recording;
at a recorded Status of a cycle that timed out in the recording the replay waits out that bound.

Without a bus (:func:`replay_in_process`, ``thmb-harness replay --in-process``) the same frames go, in the same
order, through thmb-monitor's kernel filter and its C receive, step and transmit path (can_transport.CanPath:
thmb_rx, thmb_step, thmb_tx of libthmb.so) in this process; a cycle still open at its recorded Status is closed
there as the wait bound closed it in the recording (thmb_rx_expire). No kernel, no timing: a log recorded on a
real robot is analysed on any machine, deterministically.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
import can
import numpy as np

from . import frames as F
from .can_transport import LOCKSTEP_WAIT_US, Answer, CanLink, CanPath, MonitorProcess
from .transport import OUTPUT_DTYPE, Transport, TransportError, _dtype_nj

NJ = 3
#: Signals that are wall-clock measurements (or E2E bytes), not monitor outputs.
VOLATILE_SIGNALS = {"Crc", "AliveCounter", "CostLastNs", "CostWorstNs"}
# (Overruns counts steps over a wall-clock budget: identical only when the budget is off, the default.)
#: Report keys that depend on the wall clock or the transport, not on the monitor.
VOLATILE_REPORT = {("summary", "wall_s"), ("summary", "cycles_per_s"), ("summary", "realtime_factor"),
                   ("tool", "transport"), ("diag",), ("plots",)}


@dataclass
class Recording:
    """A log split into what the harness sent and what the monitor answered."""

    msgs: list
    answers: dict = field(default_factory=dict)   # cycle -> Answer (recorded)
    emcys: list = field(default_factory=list)
    inputs: dict = field(default_factory=dict)    # cycle -> {"Desired": sig, "Encoder": sig, "Tacho": sig}
    harness_frames: int = 0
    directional: bool = False
    fs: F.FrameSet | None = None                  # the frames of the robot the log was read for


def is_harness(m, rec: "Recording", monitor_ids) -> bool:
    """True for a frame the harness sent (to be replayed), False for the monitor's."""
    if rec.directional:
        return not m.is_rx
    return m.is_error_frame or m.is_extended_id or m.arbitration_id not in monitor_ids


def read_log(path, node: int = 1, robot: str | None = None) -> Recording:
    fs = F.FrameSet(node, robot=robot)
    mon = {fs.id[n]: n for n in fs.monitor_names}
    inp = {fs.id[n]: n for n in fs.harness_names if n != "Sync"}
    # Sorted by kernel timestamp: a socket may receive the harness's own echo of a frame after the monitor's
    # answer to it (two CPUs' receive backlogs), the timestamps keep the causal order.
    rec = Recording(sorted(can.LogReader(str(path)), key=lambda m: m.timestamp), fs=fs)
    tel_target = {}
    # Direction: CanLink logs its own frames as T and everything else as R. Logs without any R frame (other
    # tools on vcan, where python-can marks every frame T) fall back to the identifiers.
    rec.directional = any(m.is_rx for m in rec.msgs)
    for m in rec.msgs:
        if is_harness(m, rec, mon):
            rec.harness_frames += 1
        if m.is_error_frame or m.is_extended_id:
            continue
        name = None if is_harness(m, rec, mon) else mon.get(m.arbitration_id)
        data = bytes(m.data)
        if name is None:
            if not is_harness(m, rec, mon):
                continue
            n = inp.get(m.arbitration_id)
            if n is not None and len(data) == fs.length[n] and F.crc_ok(data, fs.id[n]):
                sig = fs.decode(n, data, check_e2e=False)
                # the first E2E-valid frame of each kind per cycle is what the monitor used in a clean run
                rec.inputs.setdefault(int(sig["Cycle"]), {}).setdefault(n, sig)
            continue
        if len(data) != fs.length[name]:
            continue
        sig = fs.decode(name, data, check_e2e=False)
        if name == "Status":
            a = Answer(int(sig["Cycle"]), tel=[None] * fs.nj)
            a.status = sig
            rec.answers[a.cycle] = a
            tel_target[a.cycle & 0xFFFF] = a
        elif name in fs.telemetry:
            a = tel_target.get(int(sig["CycleLow"]))
            if a is not None:
                a.tel[fs.telemetry.index(name)] = sig
        elif name == "Emcy":
            rec.emcys.append(sig)
    return rec


@dataclass
class ReplayResult:
    recording: Recording
    link: CanLink
    frames_sent: int
    waits_timed_out: list
    mismatches: list
    monitor_summary: dict
    wall_s: float

    @property
    def ok(self) -> bool:
        return not self.mismatches and not self.waits_timed_out


def _diff(a: dict | None, b: dict | None, what: str, out: list, limit: int = 50) -> None:
    if a is None or b is None:
        if (a is None) != (b is None) and len(out) < limit:
            out.append(f"{what}: {'missing in replay' if b is None else 'not in the recording'}")
        return
    for k, v in a.items():
        if k in VOLATILE_SIGNALS:
            continue
        w = b.get(k)
        same = (v == w) or (isinstance(v, float) and isinstance(w, float) and math.isnan(v) and math.isnan(w))
        if not same and len(out) < limit:
            out.append(f"{what}.{k}: recorded {v!r}, replayed {w!r}")


def compare(rec: Recording, link: CanLink) -> list:
    """Differences between the recorded answers and the replayed ones (Status, Telemetry, EMCY)."""
    mism = []
    for cyc, a in sorted(rec.answers.items()):
        b = link.answers.get(cyc, Answer(cyc, tel=[None] * link.fs.nj))
        _diff(a.status, b.status, f"cycle {cyc} Status", mism)
        for j, name in enumerate(link.fs.telemetry):
            _diff(a.tel[j], b.tel[j], f"cycle {cyc} {name}", mism)
    extra = sorted(set(link.answers) - set(rec.answers))
    if extra:
        mism.append(f"replay answered cycles the recording did not: {extra[:10]}")
    if len(rec.emcys) != len(link.emcys):
        mism.append(f"EMCY: {len(rec.emcys)} recorded, {len(link.emcys)} replayed")
    for i, (a, b) in enumerate(zip(rec.emcys, link.emcys)):
        _diff(a, {k: v for k, v in b.items() if k not in ("t", "index")}, f"EMCY {i}", mism)
    return mism


def _timed_out_in_recording(m) -> bool:
    return len(m.data) >= 8 and bool(m.data[7] & 0x80)        # Status.TimedOut: bit 63


def replay(log, config: dict | None, channel: str = "vcan0", interface: str = "socketcan", node: int = 1,
           spawn: bool = True, monitor_exe=None, wait_us: int | None = None, timeout_s: float = 5.0,
           workdir=None, out_log=None, bus=None, env: dict | None = None, robot: str | None = None) -> ReplayResult:
    """Replays ``log`` against a fresh monitor (spawned with ``config`` unless spawn=False). The spawned monitor's
    wait bound is ``wait_us`` (default LOCKSTEP_WAIT_US); each wait for a recorded Status is bounded by
    timeout_s, plus the wait bound where the recording says that cycle timed out. ``robot``: the arm whose frames the
    log holds and whose thmb-monitor is spawned (default puma560)."""
    rec = read_log(log, node, robot)
    if spawn and wait_us is None:
        wait_us = LOCKSTEP_WAIT_US
    link = CanLink(channel, node, interface, bus=bus, log=out_log, robot=robot)
    proc = None
    try:
        if spawn:
            proc = MonitorProcess(channel, config, node, wait_us, monitor_exe, workdir, env=env, robot=robot)
            proc.start()
            if not link.wait_heartbeat(F.HB_BOOTUP, 30.0, proc.alive):
                raise TransportError(f"thmb-monitor did not come up: {proc.stderr_text().strip()}")
        mon = {link.fs.id[n] for n in link.fs.monitor_names}
        status_id = link.fs.id["Status"]
        timed_out = []
        sent = 0
        t0 = time.monotonic()
        for m in rec.msgs:
            if is_harness(m, rec, mon):
                out = can.Message(arbitration_id=m.arbitration_id, data=bytes(m.data), is_fd=m.is_fd,
                                  bitrate_switch=m.bitrate_switch, is_extended_id=m.is_extended_id,
                                  is_error_frame=m.is_error_frame, is_remote_frame=m.is_remote_frame,
                                  dlc=m.dlc)
                link.send_raw(out)
                sent += 1
                while link.poll(0.0):   # keep the socket drained
                    pass
            elif m.arbitration_id == status_id and len(m.data) >= 6:
                cyc = int.from_bytes(bytes(m.data[2:6]), "little")
                bound = timeout_s + (wait_us * 1e-6 if wait_us and _timed_out_in_recording(m) else 0.0)
                if link.wait_answer(cyc, bound) is None:
                    timed_out.append(cyc)
        link.drain(0.05, 2.0)
        wall = time.monotonic() - t0
        mism = compare(rec, link)
    finally:
        summary = {}
        if proc is not None:
            proc.stop()
            summary = proc.summary
        link.close()
    return ReplayResult(rec, link, sent, timed_out, mism, summary, wall)


class _NoBus:
    """CanLink's bus when there is none (in-process replay): nothing is ever received."""

    def recv(self, timeout=None):
        return None

    def shutdown(self):
        pass


def replay_in_process(log, config: dict, node: int = 1, out_log=None, robot: str | None = None) -> ReplayResult:
    """Replays ``log`` through thmb-monitor's receive, step and transmit path in this process (CanPath), no bus.
    Frames go in the recorded order; a cycle still open at its recorded Status is closed by the wait bound there
    (the recording says the monitor closed it then)."""
    rec = read_log(log, node, robot)
    link = CanLink("in-process", node, bus=_NoBus(), log=out_log, robot=robot)
    path = CanPath(config, node, robot)
    mon = {link.fs.id[n] for n in link.fs.monitor_names}
    status_id = link.fs.id["Status"]
    timed_out, sent = [], 0
    t0 = time.monotonic()

    def answer(frames, ts):
        for cid, data in frames:
            link._handle(can.Message(arbitration_id=cid, data=data, is_fd=True, bitrate_switch=True,
                                     is_extended_id=False, timestamp=ts))

    try:
        for m in rec.msgs:
            if is_harness(m, rec, mon):
                msg = can.Message(arbitration_id=m.arbitration_id, data=bytes(m.data), is_fd=m.is_fd,
                                  bitrate_switch=m.bitrate_switch, is_extended_id=m.is_extended_id,
                                  is_error_frame=m.is_error_frame, is_remote_frame=m.is_remote_frame,
                                  timestamp=m.timestamp, dlc=m.dlc)
                link.note_own(msg.arbitration_id, bytes(msg.data))
                link._handle(msg)                      # logged as ours (T), timestamp kept
                sent += 1
                if path.accepts(m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.is_error_frame):
                    answer(path.frame(m.arbitration_id, bytes(m.data)), m.timestamp)
            elif m.arbitration_id == status_id and len(m.data) >= 6:
                cyc = int.from_bytes(bytes(m.data[2:6]), "little")
                a = link.answers.get(cyc)
                if (a is None or a.status is None) and path.is_open():
                    answer(path.expire(), m.timestamp)
                if link.answers.get(cyc) is None:
                    timed_out.append(cyc)
        mism = compare(rec, link)
    finally:
        link.close()
    summary = {"cycles": path.cycles, "timed_out": path.timed_out, "filtered": path.filtered}
    return ReplayResult(rec, link, sent, timed_out, mism, summary, time.monotonic() - t0)


def answers_coverage(link: CanLink) -> dict:
    """report.coverage() of the monitor's answers on a link (complete answers, in cycle order)."""
    from .report import coverage

    done = [a for _, a in sorted(link.answers.items()) if a.complete()]
    out = np.zeros(len(done), dtype=OUTPUT_DTYPE if link.fs.nj == NJ else _dtype_nj(link.fs.nj)[1])
    status = np.zeros(len(done), dtype=np.int32)
    for i, a in enumerate(done):
        status[i] = link.fs.fill_record(a.status, a.tel, out[i])
    return coverage(out, status)


# ---------------------------------------------------------------------------------------------------- report
def scenario_of(report: dict):
    """The Scenario a report ran (its stored effective scenario)."""
    from .scenario import scenario_from_dict

    return scenario_from_dict(report["scenario"])


class ReplayTransport(Transport):
    """Feeds the simulation the replayed monitor's answers, checking every input against the log's frames."""

    name = "can"

    def __init__(self, result: ReplayResult, node: int = 1):
        self.res = result
        self.fs = result.recording.fs or F.FrameSet(node)
        self.input_mismatches: list = []

    def start(self, monitor_config: dict) -> None:
        pass

    def _check(self, k: int, in_rec) -> None:
        got = self.res.recording.inputs.get(k, {})
        want = {**{d: [("QDes", "q_des"), ("QdDes", "qd_des"), ("QddDes", "qdd_des")] for d in self.fs.desired_frames},
                "Encoder": [("QEnc", "q_enc")], "Tacho": [("QdTach", "qd_tach")]}
        for frame, pairs in want.items():
            sig = got.get(frame)
            if sig is None:
                self.input_mismatches.append(f"cycle {k}: no {frame} frame in the log")
                continue
            joints = self.fs.desired_frames.get(frame, range(self.fs.nj))
            for pre, fld in pairs:
                for j in joints:
                    a = np.float32(sig[f"{pre}{j + 1}"])
                    b = np.float32(in_rec[fld][j])
                    if not (a == b or (np.isnan(a) and np.isnan(b))) and len(self.input_mismatches) < 50:
                        self.input_mismatches.append(f"cycle {k}: {fld}[{j}] log {a!r} simulation {b!r}")
            if frame in ("Encoder", "Tacho"):
                valid = "enc_valid" if frame == "Encoder" else "tach_valid"
                for j in range(self.fs.nj):
                    if bool(sig[f"Valid{j + 1}"]) != bool(in_rec[valid][j]) and len(self.input_mismatches) < 50:
                        self.input_mismatches.append(f"cycle {k}: {valid}[{j}] differs")

    def step_record(self, in_rec, out_rec) -> int:
        k = int(in_rec["cycle"])
        self._check(k, in_rec)
        a = self.res.link.answers.get(k)
        if a is None or not a.complete():
            raise TransportError(f"replay: no answer for cycle {k}")
        return self.fs.fill_record(a.status, a.tel, out_rec)

    def step(self, inp):
        raise TransportError("ReplayTransport drives records only")


def report_diff(a, b, path=()) -> list:
    """Differences between two reports, ignoring VOLATILE_REPORT keys."""
    if path in VOLATILE_REPORT:
        return []
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if path + (k,) in VOLATILE_REPORT:
                continue
            if k not in a or k not in b:
                out.append(f"{'.'.join(path + (k,))}: only in {'replay' if k in b else 'recording'}")
            else:
                out += report_diff(a[k], b[k], path + (k,))
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{'.'.join(path)}: length {len(a)} vs {len(b)}"]
        out = []
        for i, (x, y) in enumerate(zip(a, b)):
            out += report_diff(x, y, path + (str(i),))
        return out
    if a != b:
        return [f"{'.'.join(path)}: {a!r} vs {b!r}"]
    return []


def reproduce_report(result: ReplayResult, report: dict, node: int = 1):
    """Rebuilds the report of a replayed run. Returns (report, report differences, input mismatches)."""
    from .report import build_report
    from .runner import simulate

    s = scenario_of(report)
    tp = ReplayTransport(result, node)
    sim = simulate(s, transport=tp)
    rep = json.loads(json.dumps(build_report(sim, sim.primary), default=_json_default, allow_nan=True))
    rec = json.loads(json.dumps(report))
    return rep, report_diff(_normalise(rec), _normalise(rep)), tp.input_mismatches


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x).__name__)


def _normalise(rep: dict) -> dict:
    """The report as write_report() stores it (NaN -> None), for a like-for-like comparison."""
    from .report import _jsonable

    return json.loads(json.dumps(_jsonable(rep), allow_nan=False))
