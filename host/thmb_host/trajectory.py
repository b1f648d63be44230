"""Desired joint trajectories with analytic q, qd, qdd (and jerk): per-joint sines, multi-sines, minimum-jerk moves.

Time is always ``t = t0 + k * dt`` for an integer step count ``k`` (never a running sum), so a 2 s run at 1 kHz has
no float drift: cycle 1300 is exactly ``1300 * 0.001`` s after the start.

    >>> import numpy as np
    >>> from thmb_host.trajectory import PAPER_SINE
    >>> q, qd, qdd = PAPER_SINE.sample(np.array([0.0]))
    >>> [round(float(x), 3) for x in q[0]]
    [0.0, 0.3, -0.5]

Every trajectory is a pure function of time (no state), vectorised over a 1-D array of times; ``sample(t)`` returns
three arrays of shape ``(len(t), 3)`` in rad, rad/s, rad/s^2 and ``jerk(t)`` the third derivative in rad/s^3.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

NJ = 3


def _vec3(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        a = np.full(NJ, float(a))
    if a.shape != (NJ,):
        raise ValueError(f"{name}: expected {NJ} values, got {a.shape}")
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
    phase: np.ndarray = field(default_factory=lambda: np.zeros(NJ))
    kind = "sine"

    def __post_init__(self):
        self.offset = _vec3(self.offset, "offset")
        self.amplitude = _vec3(self.amplitude, "amplitude")
        self.omega = _vec3(self.omega, "omega")
        self.phase = _vec3(self.phase, "phase")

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
    """q_d = offset + sum_c amplitude[c] * sin(omega[c] * t + phase[c]); amplitude/omega/phase are (C, 3)."""

    offset: np.ndarray
    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray | None = None
    kind = "multisine"

    def __post_init__(self):
        self.offset = _vec3(self.offset, "offset")
        self.amplitude = np.atleast_2d(np.asarray(self.amplitude, dtype=float))
        self.omega = np.atleast_2d(np.asarray(self.omega, dtype=float))
        self.phase = (np.zeros_like(self.amplitude) if self.phase is None
                      else np.atleast_2d(np.asarray(self.phase, dtype=float)))
        for nm in ("amplitude", "omega", "phase"):
            a = getattr(self, nm)
            if a.ndim != 2 or a.shape[1] != NJ or a.shape != self.amplitude.shape:
                raise ValueError(f"{nm}: expected a list of components, each {NJ} values, all the same count")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{nm}: values must be finite")

    def derivs(self, t, order):
        out = np.zeros((len(t), NJ)) + (self.offset if order == 0 else 0.0)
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
    """Point-to-point minimum-jerk moves through ``waypoints`` (P, 3), segment ``durations`` (P-1) [s], each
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
        if self.waypoints.ndim != 2 or self.waypoints.shape[1] != NJ or len(self.waypoints) < 2:
            raise ValueError(f"waypoints: expected at least 2 points of {NJ} values")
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
        out = np.zeros((len(t), NJ))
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
        self.position = _vec3(self.position, "position")

    def derivs(self, t, order):
        out = np.zeros((len(t), NJ))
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
