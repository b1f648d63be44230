"""Desired joint trajectories with analytic q, qd, qdd (and jerk): per-joint sines, multi-sines, minimum-jerk moves.

Time is always ``t = t0 + k * dt`` for an integer step count ``k`` (never a running sum), so a 2 s run at 1 kHz has
no float drift: cycle 1300 is exactly ``1300 * 0.001`` s after the start.

    >>> import numpy as np
    >>> from thmb_host.trajectory import PAPER_SINE
    >>> q, qd, qdd = PAPER_SINE.sample(np.array([0.0]))
    >>> [round(float(x), 3) for x in q[0]]
    [0.0, 0.3, -0.5]

Every trajectory is a pure function of time (no state), vectorised over a 1-D array of times; ``sample(t)`` returns
three arrays of shape ``(len(t), nj)`` in rad, rad/s, rad/s^2 and ``jerk(t)`` the third derivative in rad/s^3. The
joint count ``nj`` (1..6) is that of the vectors given (a lone number with no vector beside it: 3, the PUMA).

Named trajectories per robot (:func:`named`): the PUMA 560 joints 1-3 keep the paper's (``PAPER_SINE``,
``MULTISINE``, ``MINJERK``); any other arm gets the same three families scaled to its joint limits
(:func:`for_limits`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import MAX_JOINTS

NJ = 3          # the default robot's joint count (a trajectory given only scalars)


def _count(*xs, rows: bool = False) -> int:
    """The joint count of the vectors given (the last axis of arrays; NJ when every one is a scalar)."""
    n = {np.shape(x)[-1] for x in xs if x is not None and np.ndim(x) >= (2 if rows else 1)}
    if len(n) > 1:
        raise ValueError(f"joint vectors of different lengths {sorted(n)}")
    return n.pop() if n else NJ


def _vec3(x, name: str, n: int = NJ) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or not 1 <= n <= MAX_JOINTS:
        raise ValueError(f"{name}: expected {n} values (1..{MAX_JOINTS} joints), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: values must be finite")
    return a


class Trajectory:
    """Base class: subclasses implement ``derivs(t, order)`` for order 0..3 (t: 1-D array)."""

    kind = "base"

    def derivs(self, t: np.ndarray, order: int) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd), each ``(len(t), 3)``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return self.derivs(t, 0), self.derivs(t, 1), self.derivs(t, 2)

    def jerk(self, t) -> np.ndarray:
        """Third derivative d qdd_d / dt, ``(len(t), 3)`` [rad/s^3]."""
        return self.derivs(np.atleast_1d(np.asarray(t, dtype=float)), 3)

    def grid(self, n: int, dt: float, t0: float = 0.0) -> np.ndarray:
        """The sample times ``t0 + k*dt`` for k = 0..n-1 (integer count times dt)."""
        return t0 + np.arange(n, dtype=float) * float(dt)

    def describe(self) -> dict:
        return {"kind": self.kind}


@dataclass
class Sine(Trajectory):
    """q_d = offset + amplitude * sin(omega * t + phase), per joint (the paper's case)."""

    offset: np.ndarray
    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray = 0.0
    kind = "sine"

    def __post_init__(self):
        n = _count(self.offset, self.amplitude, self.omega, self.phase)
        self.offset = _vec3(self.offset, "offset", n)
        self.amplitude = _vec3(self.amplitude, "amplitude", n)
        self.omega = _vec3(self.omega, "omega", n)
        self.phase = _vec3(self.phase, "phase", n)

    def derivs(self, t, order):
        arg = np.outer(t, self.omega) + self.phase
        w = self.omega
        A = self.amplitude
        if order == 0:
            return self.offset + A * np.sin(arg)
        if order == 1:
            return A * w * np.cos(arg)
        if order == 2:
            return -A * w * w * np.sin(arg)
        if order == 3:
            return -A * w ** 3 * np.cos(arg)
        raise ValueError("order must be 0..3")

    def describe(self):
        return {"kind": self.kind, "offset": self.offset.tolist(), "amplitude": self.amplitude.tolist(),
                "omega": self.omega.tolist(), "phase": self.phase.tolist()}


@dataclass
class MultiSine(Trajectory):
    """q_d = offset + sum_c amplitude[c] * sin(omega[c] * t + phase[c]); amplitude/omega/phase are (C, nj)."""

    offset: np.ndarray
    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray | None = None
    kind = "multisine"

    def __post_init__(self):
        n = _count(self.amplitude, rows=True) if np.ndim(self.amplitude) >= 2 else _count(self.offset)
        self.offset = _vec3(self.offset, "offset", n)
        self.amplitude = np.atleast_2d(np.asarray(self.amplitude, dtype=float))
        self.omega = np.atleast_2d(np.asarray(self.omega, dtype=float))
        self.phase = (np.zeros_like(self.amplitude) if self.phase is None
                      else np.atleast_2d(np.asarray(self.phase, dtype=float)))
        for nm in ("amplitude", "omega", "phase"):
            a = getattr(self, nm)
            if a.ndim != 2 or a.shape[1] != n or a.shape != self.amplitude.shape:
                raise ValueError(f"{nm}: expected a list of components, each {n} values, all the same count")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{nm}: values must be finite")

    def derivs(self, t, order):
        out = np.zeros((len(t), len(self.offset))) + (self.offset if order == 0 else 0.0)
        for A, w, ph in zip(self.amplitude, self.omega, self.phase):
            arg = np.outer(t, w) + ph
            if order == 0:
                out += A * np.sin(arg)
            elif order == 1:
                out += A * w * np.cos(arg)
            elif order == 2:
                out -= A * w * w * np.sin(arg)
            elif order == 3:
                out -= A * w ** 3 * np.cos(arg)
            else:
                raise ValueError("order must be 0..3")
        return out

    def describe(self):
        return {"kind": self.kind, "offset": self.offset.tolist(), "amplitude": self.amplitude.tolist(),
                "omega": self.omega.tolist(), "phase": self.phase.tolist()}


@dataclass
class MinJerk(Trajectory):
    """Point-to-point minimum-jerk moves through ``waypoints`` (P, nj), segment ``durations`` (P-1) [s], each
    move followed by a rest of ``dwell`` s; before t = 0 and after the last move the arm holds still.

    Segment s: q = a + (b - a) * (10 s^3 - 15 s^4 + 6 s^5), s = (t - t_start) / T (zero velocity and
    acceleration at both ends, so the whole trajectory is C^2)."""

    waypoints: np.ndarray
    durations: np.ndarray
    dwell: float = 0.0
    kind = "minjerk"

    def __post_init__(self):
        self.waypoints = np.atleast_2d(np.asarray(self.waypoints, dtype=float))
        self.durations = np.atleast_1d(np.asarray(self.durations, dtype=float))
        if self.waypoints.ndim != 2 or not 1 <= self.waypoints.shape[1] <= MAX_JOINTS or len(self.waypoints) < 2:
            raise ValueError(f"waypoints: expected at least 2 points of 1..{MAX_JOINTS} values")
        if self.durations.shape != (len(self.waypoints) - 1,):
            raise ValueError(f"durations: expected {len(self.waypoints) - 1} values (one per move)")
        if not np.all(self.durations > 0) or not np.all(np.isfinite(self.durations)):
            raise ValueError("durations: must be > 0 and finite")
        if not np.all(np.isfinite(self.waypoints)):
            raise ValueError("waypoints: values must be finite")
        if not (self.dwell >= 0 and np.isfinite(self.dwell)):
            raise ValueError("dwell: must be >= 0")
        self._starts = np.concatenate([[0.0], np.cumsum(self.durations + self.dwell)[:-1]])

    def derivs(self, t, order):
        out = np.zeros((len(t), self.waypoints.shape[1]))
        if order == 0:
            out[:] = self.waypoints[0]
        for i, (t0, T) in enumerate(zip(self._starts, self.durations)):
            a, b = self.waypoints[i], self.waypoints[i + 1]
            s = np.clip((t - t0) / T, 0.0, 1.0)
            inside = (t > t0) & (t < t0 + T)
            if order == 0:
                after = t >= t0 + T
                p = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
                out[inside] = a + np.outer(p[inside], b - a)
                out[after] = b
            else:
                if order == 1:
                    p = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T
                elif order == 2:
                    p = (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2
                elif order == 3:
                    p = (60 - 360 * s + 360 * s ** 2) / T ** 3
                else:
                    raise ValueError("order must be 0..3")
                out[inside] += np.outer(p[inside], b - a)
        return out

    def describe(self):
        return {"kind": self.kind, "waypoints": self.waypoints.tolist(), "durations": self.durations.tolist(),
                "dwell": float(self.dwell)}


@dataclass
class Hold(Trajectory):
    """q_d = position for all t (qd_d = qdd_d = 0)."""

    position: np.ndarray
    kind = "hold"

    def __post_init__(self):
        self.position = _vec3(self.position, "position", _count(self.position))

    def derivs(self, t, order):
        out = np.zeros((len(t), len(self.position)))
        if order == 0:
            out[:] = self.position
        return out

    def describe(self):
        return {"kind": self.kind, "position": self.position.tolist()}


@dataclass
class Shifted(Trajectory):
    """``base`` started ``t0`` seconds in: q_d(t) = base.q_d(t + t0) (to test other phases of a trajectory)."""

    base: Trajectory
    t0: float

    @property
    def kind(self):  # type: ignore[override]
        return self.base.kind

    def derivs(self, t, order):
        return self.base.derivs(t + self.t0, order)

    def describe(self):
        d = self.base.describe()
        d["t0_s"] = float(self.t0)
        return d


#: The paper's case (threshold-rigor.md section 6): q_d = [0, 0.3, -0.5] + [0.8, 0.5, 0.6] sin([1.5, 2.0, 2.5] t).
PAPER_SINE = Sine(offset=[0.0, 0.3, -0.5], amplitude=[0.8, 0.5, 0.6], omega=[1.5, 2.0, 2.5])

#: A richer excitation: three incommensurate components per joint (peak |qdd| about 3-5 rad/s^2).
MULTISINE = MultiSine(offset=[0.2, 0.1, -0.3],
                      amplitude=[[0.4, 0.3, 0.3], [0.15, 0.12, 0.2], [0.05, 0.05, 0.06]],
                      omega=[[1.1, 1.7, 2.3], [3.1, 4.3, 3.7], [7.3, 6.1, 8.9]],
                      phase=[[0.0, 0.5, 1.0], [1.3, 0.2, 2.1], [0.7, 2.9, 0.4]])

#: Fast point-to-point moves (0.4 s each, peak |qdd| about 5-9 rad/s^2), then back.
MINJERK = MinJerk(waypoints=[[0.0, 0.3, -0.5], [0.6, -0.1, 0.2], [-0.3, 0.5, -0.8], [0.0, 0.3, -0.5]],
                  durations=[0.4, 0.45, 0.4], dwell=0.05)

NAMED = {"paper": PAPER_SINE, "multisine": MULTISINE, "minjerk": MINJERK}

# ---- any other arm: the same families, scaled to its joint limits ------------------------------------------------
#: Per-joint patterns, joints 1..6 (the first three are the paper's sine): centre, sine amplitude and frequency.
_CENTRE = np.array([0.0, 0.3, -0.5, 0.2, -0.3, 0.4])
_AMP = np.array([0.8, 0.5, 0.6, 0.5, 0.6, 0.7])
_OMEGA = np.array([1.5, 2.0, 2.5, 1.7, 2.3, 2.9])
#: Shares of a joint's limits the scaled trajectories use at most: |q - centre| <= Q_SHARE q_limit,
#: |qd| <= QD_SHARE qd_limit, |qdd| <= QDD_SHARE qdd_limit (they stay well inside the monitor's range checks).
Q_SHARE, QD_SHARE, QDD_SHARE = 0.25, 0.4, 0.1


def for_limits(q_limit, qd_limit, qdd_limit) -> dict:
    """{"sine", "multisine", "minjerk"} for an arm of len(q_limit) joints: the paper's families (centre, amplitude
    and frequency patterns of joints 1-3 extended to 6 joints), each joint's amplitude cut to Q_SHARE of its
    q_limit and its frequencies lowered until the peak velocity and acceleration stay within QD_SHARE / QDD_SHARE of
    its qd_limit / qdd_limit. Deterministic; a pure function of the limits."""
    ql, vl, al = (np.asarray(x, dtype=float) for x in (q_limit, qd_limit, qdd_limit))
    n = len(ql)
    if not 1 <= n <= MAX_JOINTS:
        raise ValueError(f"1..{MAX_JOINTS} joints, got {n}")
    A = np.minimum(_AMP[:n], Q_SHARE * ql)
    centre = np.clip(_CENTRE[:n], -(ql - A), ql - A)

    def slow(amp, w):
        """Per-joint factor <= 1 on the frequencies w ((C, n), amplitudes amp (C, n)) so that the peak velocity
        sum amp*w stays within QD_SHARE qd_limit and the peak acceleration sum amp*w^2 within QDD_SHARE qdd_limit."""
        v, a = (amp * w).sum(axis=0), (amp * w * w).sum(axis=0)
        return np.minimum(1.0, np.minimum(QD_SHARE * vl / np.maximum(v, 1e-12), np.sqrt(QDD_SHARE * al /
                                                                                         np.maximum(a, 1e-12))))

    r6 = lambda x: np.round(np.asarray(x, dtype=float), 6)  # noqa: E731 - tidy numbers in scenario dumps
    sine = Sine(offset=r6(centre), amplitude=r6(A), omega=r6(_OMEGA[:n] * slow(A[None], _OMEGA[None, :n])))
    comp_a = np.array([[0.5], [0.19], [0.07]]) * A            # three components, as MULTISINE's shares
    comp_w = np.array([[0.73], [2.1], [4.9]]) * _OMEGA[:n]
    phase = np.array([[0.0, 0.5, 1.0, 1.5, 0.3, 2.2], [1.3, 0.2, 2.1, 0.9, 2.6, 0.1],
                      [0.7, 2.9, 0.4, 1.8, 1.1, 2.4]])[:, :n]
    multi = MultiSine(offset=r6(centre), amplitude=r6(comp_a), omega=r6(comp_w * slow(comp_a, comp_w)), phase=phase)
    steps = np.array([[0.6, -0.4, 0.7, 0.5, -0.5, 0.6], [-0.9, 0.6, -1.0, -0.8, 0.8, -0.9]])[:, :n] * (A / _AMP[:n])
    wp = r6(np.vstack([centre, centre + steps[0], centre + steps[0] + steps[1], centre]))
    durs = []
    for a, b in zip(wp[:-1], wp[1:]):
        d = np.abs(b - a)
        # minimum jerk: peak |qd| = 1.875 d / T, peak |qdd| = 5.774 d / T^2
        durs.append(float(max(0.4, np.max(1.875 * d / (QD_SHARE * vl)), np.max(np.sqrt(5.774 * d / (QDD_SHARE * al))))))
    minjerk = MinJerk(waypoints=wp, durations=[math.ceil(x * 1000) / 1000 for x in durs], dwell=0.05)
    return {"sine": sine, "multisine": multi, "minjerk": minjerk}


def named(robot: str = "puma560", limits: dict | None = None) -> dict:
    """The named trajectories of a robot: the PUMA's ``paper`` (= ``sine``), ``multisine``, ``minjerk``; any other
    arm's :func:`for_limits` of its limits (``limits``: q_limit, qd_limit, qdd_limit, from its description)."""
    if robot == "puma560":
        return dict(NAMED, sine=PAPER_SINE)
    if limits is None:
        raise ValueError(f"robot {robot!r}: named trajectories need its joint limits")
    return for_limits(limits["q_limit"], limits["qd_limit"], limits["qdd_limit"])
