"""Fixtures of the virtual-CAN hardware-in-the-loop suite (run it with `make hil`).

Needs a SocketCAN kernel with vcan0 up at mtu 72 (make hil provides it natively or in a virtme-ng guest).
Without one the suite is skipped, or fails when THMB_HIL_REQUIRE=1 (set by tools/hil.sh).

The monitor under test is the sanitizer build ($THMB_MONITOR_SAN, ASan+UBSan) when it exists, else
$THMB_MONITOR. Every test checks that it exits 0 on SIGTERM with a clean sanitizer log.
"""
from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

import numpy as np
import pytest

from thmb_host import frames as F
from thmb_host.can_transport import CanLink, MonitorProcess, default_monitor_path
from thmb_host.rx_model import RxModel

CHANNEL = os.environ.get("THMB_HIL_CHANNEL", "vcan0")
REPO = Path(__file__).resolve().parents[2]
SAN_MARKERS = ("runtime error:", "AddressSanitizer", "LeakSanitizer", "UndefinedBehaviorSanitizer")


def _have_vcan(ch: str) -> str | None:
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except (OSError, AttributeError) as e:
        return f"no SocketCAN ({e})"
    try:
        s.bind((ch,))
    except OSError as e:
        return f"no {ch} ({e})"
    finally:
        s.close()
    try:
        mtu = int(Path(f"/sys/class/net/{ch}/mtu").read_text())
    except OSError:
        mtu = 0
    return None if mtu == 72 else f"{ch} mtu {mtu}, CAN FD needs 72"


def pytest_configure(config):
    config.addinivalue_line("markers", "soak: long soak over vcan (make hil-soak)")
    config.addinivalue_line("markers", "post: host-side checks of the bus runs' artifacts (after the guest)")


def pytest_collection_modifyitems(config, items):
    mexpr = config.getoption("-m") or ""
    for it in items:
        if "soak" in it.keywords and "soak" not in mexpr:
            it.add_marker(pytest.mark.skip(reason="soak runs with `make hil-soak` (-m soak)"))


@pytest.fixture(scope="session")
def vcan():
    why = _have_vcan(CHANNEL)
    if why:
        if os.environ.get("THMB_HIL_REQUIRE") == "1":
            pytest.fail(f"HIL needs {CHANNEL}: {why}")
        pytest.skip(f"HIL needs {CHANNEL}: {why} (run `make hil`)")
    return CHANNEL


@pytest.fixture(scope="session")
def monitor_exe():
    san = os.environ.get("THMB_MONITOR_SAN")
    if san and Path(san).exists():
        return Path(san)
    p = default_monitor_path()
    if not p.exists():
        pytest.fail(f"{p} missing: make thmb-monitor")
    return p


@pytest.fixture(scope="session")
def hil_out():
    p = Path(os.environ.get("HIL_OUT", REPO / "out" / "hil"))
    p.mkdir(parents=True, exist_ok=True)
    return p


def reference(name: str, hil_out: Path) -> dict:
    """The in-process reference of a scenario (test/hil/prepare.py): computed natively before the guest boots
    (tools/hil.sh), or here when missing (a native vcan run without the script)."""
    d = hil_out / "ref" / name
    if not (d / "outputs.npy").exists():
        import sys

        sys.path.insert(0, str(Path(__file__).parent))
        from prepare import prepare

        prepare(hil_out)
    return {"inputs": np.load(d / "inputs.npy"), "outputs": np.load(d / "outputs.npy"),
            "status": np.load(d / "status.npy"), "report": json.loads((d / "report.json").read_text()),
            "config": json.loads((d / "config.json").read_text()), "dir": d}


@pytest.fixture(scope="session")
def healthy_inputs(hil_out):
    """The monitor inputs of the paper's fault-free run (2000 cycles, as MonitorInput) and its monitor config."""
    from thmb_host.transport import MonitorInput

    ref = reference("paper-fault-free", hil_out)
    assert ref["report"]["summary"]["false_alarm_count"] == 0
    return [MonitorInput.from_record(r) for r in ref["inputs"]], ref["config"]


def monitor_env() -> dict:
    env = dict(os.environ)
    env.setdefault("ASAN_OPTIONS", "detect_leaks=1:halt_on_error=1:abort_on_error=0")
    env.setdefault("UBSAN_OPTIONS", "halt_on_error=1:print_stacktrace=1")
    return env


class Harness:
    """A monitor process, the harness's CAN link and the receiver model that predicts every verdict.

    ``cycle()`` sends one cycle (with optional injections) and collects its Status when the model says its
    SYNC opened a cycle; after every Status it checks that the monitor's receive counters equal the model's
    at the moment that cycle closed, and that no sensor is flagged faulty (no false fault from bad traffic)."""

    def __init__(self, channel, exe, config, out: Path, wait_us=2000000, node=1, log=True, fast=False,
                 close_by_sync=True, extra_args=(), expect=None):
        out.mkdir(parents=True, exist_ok=True)
        self.out = out
        self.wait_s = wait_us * 1e-6
        self.node = node
        self.proc = MonitorProcess(channel, config, node, wait_us, exe, out / "monitor", extra_args,
                                   env=monitor_env())
        self.link = CanLink(channel, node, log=[str(out / "can.log")] if log else None)
        self.fs = self.link.fs
        self.model = RxModel(node)
        self.proc.start()
        assert self.link.wait_heartbeat(F.HB_BOOTUP, 30.0, self.proc.alive), self.proc.stderr_text()
        self.answered = 0
        self.syncs_accepted = 0
        self.fast = fast              # cycle() sends through the raw socket (soak: ~10x cheaper under TCG)
        self.close_by_sync = close_by_sync
        self.pending: int | None = None
        self.by_cycle: dict = {}
        self.statuses = []
        # expect: {"outputs": OUTPUT_DTYPE records by cycle, "status": step statuses, "detections": n, "emcy": n}:
        # every answer must equal the in-process reference bit for bit (then isolations are expected), else no
        # sensor may be flagged
        self.expect = expect
        # without expect: the isolation states each joint may report (1-based; the soak's fault segment allows
        # joint 1's encoder) and the detections (EMCYs) the run may raise
        self.allow_iso = {1: {0}, 2: {0}, 3: {0}}
        self.allow_events = 0
        self._iso_seen = {1: 0, 2: 0, 3: 0}

    def passes_filter(self, can_id: int, extended: bool = False) -> bool:
        return not extended and (can_id == F.SYNC_ID or (can_id & F.NODE_MASK) == self.node)

    def send(self, can_id: int, data: bytes, fd: bool = True) -> str | None:
        """Sends one frame; returns the model's verdict (None: the kernel filter drops it)."""
        self.link.send(can_id, data, fd=fd)
        return self.model.frame(can_id, data) if self.passes_filter(can_id) else None

    def send_fast(self, can_id: int, data: bytes) -> str | None:
        """As send(), through the bus's raw socket (a struct canfd_frame per write: ~10x cheaper under TCG)."""
        import struct

        self.link.note_own(can_id, data)
        frame = struct.pack("=IBB2x64s", can_id, len(data), 0x01, bytes(data))   # CANFD_BRS
        for attempt in range(1000):
            try:
                self.link.bus.socket.send(frame)
                break
            except OSError as e:           # ENOBUFS: the queue is full for a moment
                if e.errno not in (105, 11) or attempt == 999:
                    raise
                self.link.enobufs += 1
                time.sleep(0.001)
        self.link.frames_sent += 1
        return self.model.frame(can_id, data) if self.passes_filter(can_id) else None

    def frames_of(self, inp):
        return dict(zip(F.HARNESS_FRAMES, self.fs.harness_frames(inp)))

    def cycle(self, inp, drop=(), replace=None, before=(), after_sync=(), after=(), timeout_s: float = 10.0):
        """One cycle: [before...] SYNC [after_sync...] Desired Encoder Tacho [after...], where ``drop`` names
        frames not sent and ``replace`` maps a name to the (id, data) sent instead.

        A complete cycle is answered at once and waited for. An incomplete one (a frame dropped or rejected)
        is, with close_by_sync (the default), left open: the next cycle's SYNC closes it, so no test waits for
        the wait bound (under TCG a stall longer than the bound would otherwise turn frames late). Without
        close_by_sync, or when the next SYNC is not accepted, the harness waits for the bound to expire.
        Answers are collected in ``self.by_cycle``; returns the answer of this cycle if it is in, else None."""
        fr = self.frames_of(inp)
        send = self.send_fast if self.fast else self.send
        for f in before:
            send(*f)
        opened = False
        if "Sync" not in drop:
            opened = send(*((replace or {}).get("Sync", fr["Sync"]))) == "accepted"
        self._settle_pending(timeout_s)          # a previous cycle closed by this SYNC (or by its bound)
        for f in after_sync:
            send(*f)
        for n in ("Desired", "Encoder", "Tacho"):
            if n not in drop:
                send(*((replace or {}).get(n, fr[n])))
        for f in after:
            send(*f)
        if not opened:
            return None
        self.syncs_accepted += 1
        k = int(inp.cycle)
        if self.model.open and self.model.cycle == k:        # incomplete: still open
            self.pending = k
            if not self.close_by_sync:
                self._settle_pending(timeout_s)
            return self.by_cycle.get(k)
        self._wait(k, timeout_s)
        return self.by_cycle[k]

    def _settle_pending(self, timeout_s: float) -> None:
        """Waits for the answer of a cycle left open; when the model still has it open (no new SYNC closed
        it), the monitor closes it by its wait bound: the model follows after the answer arrived."""
        if self.pending is None:
            return
        k, self.pending = self.pending, None
        self._wait(k, timeout_s)

    def _wait(self, k: int, timeout_s: float) -> None:
        a = self.link.wait_answer(k, self.wait_s + timeout_s)
        if a is None:
            L = self.link
            part = L.answers.get(k)
            raise AssertionError(
                f"no complete answer for cycle {k} (have status: {part is not None and part.status is not None}, "
                f"telemetry: {None if part is None else [t is not None for t in part.tel]}); harness saw "
                f"{L.frames_seen} frames, last answers {sorted(L.answers)[-3:]}, E2E {L.e2e_errors}, orphan "
                f"telemetry {L.orphan_telemetry}; monitor alive {self.proc.alive()}: {self.proc.stderr_text()[-1500:]}")
        if self.model.open and self.model.cycle == k:
            self.model.expire()                 # the monitor closed it by its wait bound
        self.by_cycle[k] = a
        self.check(a)

    def check(self, a) -> None:
        self.answered += 1
        self.statuses.append(a)
        st = a.status
        got = a.counters
        want = self.model.snapshots.get(a.cycle)       # the counters when the model closed that cycle
        assert got == want, f"cycle {a.cycle}: monitor counters {got}, model {want}"
        if self.expect is not None:
            from thmb_host.transport import OUTPUT_DTYPE

            buf = np.zeros(1, dtype=OUTPUT_DTYPE)
            rec = buf[0]
            status = self.fs.fill_record(st, a.tel, rec)
            ref = self.expect["outputs"][a.cycle]
            assert status == int(self.expect["status"][a.cycle]), f"cycle {a.cycle}: step status {status}"
            assert rec.tobytes() == ref.tobytes(), f"cycle {a.cycle}: bus {rec} != in-process {ref}"
            return
        changed = False
        for j in (1, 2, 3):
            iso = st[f"Isolation{j}"]
            assert iso in self.allow_iso[j], f"cycle {a.cycle}: false fault on joint {j}: {st}"
            assert st[f"EncFault{j}"] == int(iso in (2, 4)) and st[f"TachFault{j}"] == int(iso in (3, 4)), st
            changed = changed or iso != self._iso_seen[j]
            self._iso_seen[j] = iso
        assert (st["Flags"] & 0x1 == 0) or changed, f"cycle {a.cycle}: NEW_FAULT without an isolation change"

    def finish(self) -> dict:
        self._settle_pending(10.0)
        self.link.drain(0.05, 2.0)
        rc = self.proc.stop()
        self.link.close()
        err = self.proc.stderr_text()
        assert rc == 0, f"thmb-monitor exit {rc}: {err[-2000:]}"
        assert not any(m in err for m in SAN_MARKERS), err[-4000:]
        s = self.proc.summary
        assert s, "no summary line"
        for r, v in self.model.counts.items():
            assert s[r] == v, f"summary {r}={s[r]}, model {v}"
        assert s["kernel_drops"] == 0 and s["bad_reads"] == 0 and s["tx_drops"] == 0 and s["tx_range_errors"] == 0
        assert s["cycles"] == self.answered, f"monitor stepped {s['cycles']} cycles, harness saw {self.answered}"
        want = ((self.allow_events, self.allow_events) if self.expect is None
                else (self.expect["detections"], self.expect["emcy"]))
        assert (s["detections"], s["emcy"]) == want, f"detections {s['detections']}, emcy {s['emcy']}, want {want}"
        (self.out / "summary.json").write_text(json.dumps(s, indent=2) + "\n")
        return s


@pytest.fixture
def harness(vcan, monitor_exe, healthy_inputs, hil_out, request):
    made = []

    def make(wait_us=2000000, log=True, fast=False, exe=None, close_by_sync=True, extra_args=(), config=None,
             expect=None):
        h = Harness(vcan, exe or monitor_exe, config or healthy_inputs[1], hil_out / request.node.name, wait_us,
                    log=log, fast=fast, close_by_sync=close_by_sync, extra_args=extra_args, expect=expect)
        made.append(h)
        return h
    yield make
    for h in made:
        if h.proc.alive():
            h.proc.stop()
        h.link.close()
