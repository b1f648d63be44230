"""A Python model of the monitor's receiver (firmware/can/thmb_rx.c): the verdict of every frame and the
cycles it closes, from the rules in thmb_rx.h. An independent second implementation, used as the test
oracle (test/py compares it with the C receiver on random traffic; test/hil predicts the monitor's receive
counters with it) and to analyse recorded logs.

    >>> m = RxModel(node=1)
    >>> m.frame(0x080, FrameSet(1).sync(5, 0))
    'accepted'
"""
from __future__ import annotations

import math

from .frames import NJ, SYNC_ID, E2EReceiver, FrameSet

KINDS = ("Desired", "Encoder", "Tacho", "Sync")
RANGE = {"QDes": 1000.0, "QdDes": 1000.0, "QddDes": 100000.0, "QEnc": 1000.0, "QdTach": 1000.0}


class RxModel:
    """Verdicts ('accepted', 'unknown_id', 'length', 'crc', 'repeated', 'sequence', 'nonfinite', 'range',
    'late', 'early', 'duplicate') and counters ('missing' too) of thmb_rx for one node."""

    def __init__(self, node: int = 1):
        self.fs = FrameSet(node)
        self.ids = {self.fs.id[k]: k for k in KINDS}
        self.e2e = {k: E2EReceiver() for k in KINDS}
        self.counts = {r: 0 for r in ("accepted", "unknown_id", "length", "crc", "repeated", "sequence",
                                      "nonfinite", "range", "late", "early", "duplicate", "missing")}
        self.cycle = 0
        self.last_closed = 0
        self.have_sync = self.open = self.have_closed = False
        self.got: set = set()
        self.closed: list = []      # (cycle, timed_out, missing kinds) of every closed cycle
        self.snapshots: dict = {}   # cycle -> the counters when it closed (what its Status frame carries)

    def _close(self, timed_out: bool) -> None:
        miss = [k for k in KINDS[:3] if k not in self.got]
        self.counts["missing"] += len(miss)
        self.closed.append((self.cycle, timed_out, miss))
        self.snapshots[self.cycle] = {r: v for r, v in self.counts.items() if r != "accepted"}
        self.open = False
        self.have_closed = True
        self.last_closed = self.cycle

    def expire(self) -> bool:
        if self.open:
            self._close(True)
            return True
        return False

    def frame(self, can_id: int, data: bytes, extended: bool = False) -> str:
        r = self._verdict(can_id, bytes(data), extended)
        self.counts[r] += 1
        if r == "accepted" and self.ids.get(can_id) != "Sync" and self.got == set(KINDS[:3]):
            self._close(False)
        return r

    def _verdict(self, can_id: int, data: bytes, extended: bool) -> str:
        kind = None if extended else self.ids.get(can_id)
        if kind is None:
            return "unknown_id"
        if len(data) != self.fs.length[kind]:
            return "length"
        cls = self.e2e[kind].check(data, self.fs.length[kind], self.fs.id[kind], 0)
        if cls != "OK":
            return {"REPEATED": "repeated", "WRONG_SEQUENCE": "sequence", "CRC_ERROR": "crc"}.get(cls, "length")
        sig = self.fs.decode(kind, data, check_e2e=False)
        cyc = int(sig["Cycle"])
        if kind == "Sync":
            if (self.open and cyc == self.cycle) or (self.have_closed and cyc == self.last_closed):
                return "duplicate"
            if self.open:
                self._close(True)
            self.cycle, self.open, self.have_sync, self.got = cyc, True, True, set()
            return "accepted"
        if not self.have_sync:
            return "early"
        d = (cyc - self.cycle) & 0xFFFFFFFF
        if d == 0:
            if not self.open:
                return "late"
            if kind in self.got:
                return "duplicate"
        elif d >= 0x80000000:
            return "late"
        else:
            return "early"
        pre = {"Desired": ("QDes", "QdDes", "QddDes"), "Encoder": ("QEnc",), "Tacho": ("QdTach",)}[kind]
        nonfinite = rng = False
        for p in pre:
            for j in range(NJ):
                if kind != "Desired" and not sig[f"Valid{j + 1}"]:
                    continue
                v = float(sig[f"{p}{j + 1}"])
                if not math.isfinite(v):
                    nonfinite = True
                elif abs(v) > RANGE[p]:
                    rng = True
        if nonfinite:
            return "nonfinite"
        if rng:
            return "range"
        self.got.add(kind)
        return "accepted"


SYNC = SYNC_ID
