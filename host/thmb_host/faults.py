"""Sensor faults: what a failing encoder or tachometer reports instead of its healthy reading.

A fault belongs to one sensor (``"encoder"`` or ``"tacho"``) of one joint (1..NJ of the robot) and starts at ``onset_s``.
It changes only what that sensor reports; the plant is untouched (the controller sees the faulty value unless it
uses the monitor's validated values, ``controller.substitution``).

Onset convention: the sensor fails at time ``onset_s``; the sample taken at t = k*dt is faulty when
``t > onset_s``: the first faulty sample is ``onset_cycle = floor(onset_s/dt) + 1`` (a sample taken exactly at
onset_s was latched just before the failure). The paper's joint-1 encoder failure at 1.3 s therefore first shows
in the sample of cycle 1301 (t = 1.301 s), and a monitor that flags it "on the first faulty sample" reports
cycle 1301, latency 0. A fault with ``duration_s`` ends after that many seconds (samples with
t > onset_s + duration_s are healthy again); default: until the end of the run.

Kinds (``r`` = healthy reading of the sample, ``t`` its time, ``u`` = rad for an encoder, rad/s for a tachometer):

============== ========================================== ===========================================
kind           reports                                    parameters
============== ========================================== ===========================================
stuck          ``value``, default the last healthy         value [u] (optional)
               reading before onset (frozen output)
zero           0                                          -
dropout        no sample: valid flag false, value NaN     -
bias           r + size                                   size [u]
gain           (1 + size) * r                             size [-] (relative gain error)
drift          r + size * (t - onset_s)                   size [u/s] (ramp rate)
noise          r + n, n ~ uniform(-size, size), seeded    size [u], duration_s (default 0.1 s), seed
intermittent   r + size while ``(t - onset_s) mod period   size [u], period_s (default 0.1 s),
               < on_s``, r otherwise                      on_s (default 0.01 s)
============== ========================================== ===========================================
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import MAX_JOINTS

SENSORS = ("encoder", "tacho")
KINDS = ("stuck", "zero", "dropout", "bias", "gain", "drift", "noise", "intermittent")
#: Kinds whose strength is the parameter ``size`` (used by the campaign's minimum-detectable-size bisection).
SIZED = ("bias", "gain", "drift", "noise", "intermittent")
UNITS = {"encoder": "rad", "tacho": "rad/s"}


def onset_cycle(onset_s: float, dt: float) -> int:
    """First faulty sample: the smallest k with k*dt > onset_s (with a 1e-6-step tolerance on the ratio)."""
    return int(math.floor(onset_s / dt + 1e-6)) + 1


@dataclass
class Fault:
    """One sensor fault (see the module docstring for kinds and parameters). ``joint`` is 1-based."""

    joint: int
    sensor: str
    kind: str
    onset_s: float
    size: float = 0.0
    value: float | None = None
    duration_s: float | None = None
    period_s: float = 0.1
    on_s: float = 0.01
    seed: int = 0
    # filled by bind()
    dt: float = field(default=0.0, repr=False)
    k_on: int = field(default=0, repr=False)
    k_end: int = field(default=0, repr=False)
    _held: float | None = field(default=None, repr=False)
    _noise: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        if self.sensor not in SENSORS:
            raise ValueError(f"sensor must be one of {SENSORS} (got {self.sensor!r})")
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS} (got {self.kind!r})")
        if not (isinstance(self.joint, int) and 1 <= self.joint <= MAX_JOINTS):
            raise ValueError(f"joint must be 1..{MAX_JOINTS} (got {self.joint!r}; a scenario checks it against its "
                             "robot's joint count)")
        if self.kind == "noise" and self.duration_s is None:
            self.duration_s = 0.1

    @property
    def j(self) -> int:
        """0-based joint index."""
        return self.joint - 1

    def bind(self, dt: float, n: int) -> "Fault":
        """Fixes the cycle numbers for a run of n samples at step dt; resets the stuck memory. Returns self."""
        self.dt = float(dt)
        self.k_on = onset_cycle(self.onset_s, dt)
        if self.duration_s is None:
            self.k_end = n + 1
        else:
            self.k_end = onset_cycle(self.onset_s + self.duration_s, dt)
        self._held = None if self.value is None else float(self.value)
        if self.kind == "noise":
            rng = np.random.default_rng(self.seed)
            self._noise = rng.uniform(-1.0, 1.0, size=max(self.k_end - self.k_on, 0)) * self.size
        return self

    def active(self, k: int) -> bool:
        return self.k_on <= k < self.k_end

    def observe(self, k: int, healthy: float) -> None:
        """Called with every healthy reading before the fault is active (the stuck fault remembers the last)."""
        if self.kind == "stuck" and self.value is None and k < self.k_on:
            self._held = healthy

    def apply(self, k: int, r: float) -> tuple[float, bool]:
        """(reported value, valid flag) of sample k whose healthy reading is r. Only call when active(k)."""
        kind = self.kind
        if kind == "bias":
            return r + self.size, True
        if kind == "drift":
            return r + self.size * (k * self.dt - self.onset_s), True
        if kind == "gain":
            return (1.0 + self.size) * r, True
        if kind == "stuck":
            return (r if self._held is None else self._held), True
        if kind == "zero":
            return 0.0, True
        if kind == "dropout":
            return math.nan, False
        if kind == "noise":
            return r + float(self._noise[k - self.k_on]), True
        # intermittent
        ph = math.fmod(k * self.dt - self.onset_s, self.period_s)
        return (r + self.size if ph < self.on_s else r), True

    def series(self, healthy: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Applies the fault to a whole healthy stream (samples 0..n-1): (reported, valid). For tests and plots;
        the runner applies the same per-sample code in the loop."""
        n = len(healthy)
        self.bind(dt, n)
        out = np.array(healthy, dtype=float)
        valid = np.ones(n, dtype=bool)
        for k in range(n):
            if self.active(k):
                out[k], valid[k] = self.apply(k, float(healthy[k]))
            else:
                self.observe(k, float(healthy[k]))
        return out, valid

    def describe(self) -> dict:
        d = {"joint": self.joint, "sensor": self.sensor, "kind": self.kind, "onset_s": self.onset_s}
        if self.kind in SIZED:
            d["size"] = self.size
            d["unit"] = UNITS[self.sensor] + ("/s" if self.kind == "drift" else "") if self.kind != "gain" else "1"
        if self.value is not None:
            d["value"] = self.value
        if self.duration_s is not None:
            d["duration_s"] = self.duration_s
        if self.kind == "intermittent":
            d["period_s"] = self.period_s
            d["on_s"] = self.on_s
        if self.kind == "noise":
            d["seed"] = self.seed
        return d
