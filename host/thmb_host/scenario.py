"""Scenarios: one TOML file = one closed-loop run (trajectory, controller, plant, sensors, faults, monitor).

Every field, its unit, range and default is documented in docs/scenarios.md. Validation is strict: an unknown
key, a wrong type or an out-of-range value raises :class:`ScenarioError` whose message starts with the key::

    ScenarioError("faults[0].onset_s: must be >= 0 (got -1)")

The top-level key ``robot`` (default ``"puma560"``; the command line's ``--robot`` overrides it) names the arm,
robots/<robot>/: per-joint vectors have its NJ entries, per-parameter vectors its NP, a fault's joint is 1..NJ, and
the default trajectories are the paper's for the PUMA 560 joints 1-3, the same families scaled to the joint limits
for any other arm (trajectory.named).

    >>> from thmb_host.scenario import parse_scenario
    >>> s = parse_scenario({"duration_s": 0.5})
    >>> s.n_steps
    500
"""
from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from . import DEFAULT_ROBOT
from . import trajectory as tr
from .faults import KINDS, SENSORS, Fault
from .puma import PAYLOAD_POINT

NJ = 3          # the default robot's (puma560) joint and parameter counts
NP = 9
MODES = ("box", "paper-l2", "fixed")
SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"


# thmb_config_t fields and their shapes (1 = scalar), straight from the ctypes mirror of thmb.h (_clib's Config of
# the robot, laid out for its NJ and NP; no library needed), so a field added to the C struct is accepted here at
# once; integer fields with their largest value.
@lru_cache(maxsize=None)
def monitor_fields(robot: str = DEFAULT_ROBOT):
    import ctypes

    from ._clib import binding

    shapes, ints = {}, {}
    for name, ty in binding(robot).Config._fields_:
        shapes[name] = getattr(ty, "_length_", 1)
        if name not in ("mode", "substitution") and ty in (ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint32):
            ints[name] = 2 ** (8 * ctypes.sizeof(ty)) - 1
    return shapes, ints


MONITOR_FIELDS, MONITOR_INT = monitor_fields()


@lru_cache(maxsize=None)
def robot_sizes(robot: str) -> tuple[int, int]:
    """(NJ, NP) of a robot (robots/<robot>/gen/robot.json); ScenarioError naming the key when it is unknown."""
    from ._clib import BindingError
    from ._clib import robot_sizes as sizes

    try:
        sz = sizes(robot)
    except BindingError as e:
        raise ScenarioError(f"robot: {e}") from None
    return sz["nj"], sz["np"]

@lru_cache(maxsize=None)
def robot_payload_point(robot: str) -> list[float]:
    """The default payload point of a robot (the last link's frame, [m]): the PUMA-3's wrist centre, else robot.toml's
    uncertainty.payload_point (robots/<robot>/gen/robot.json), else its origin (the monitor's default likewise)."""
    if robot == DEFAULT_ROBOT:
        return PAYLOAD_POINT.tolist()
    import json

    from ._clib import REPO

    g = json.loads((REPO / "robots" / robot / "gen" / "robot.json").read_text())
    return [float(x) for x in g.get("uncertainty", {}).get("payload_point", [0.0, 0.0, 0.0])]


class ScenarioError(ValueError):
    """A scenario file or table is invalid; the message starts with the offending key."""


# ---------------------------------------------------------------------------------------------------- readers
class _Table:
    """Reads keys of one TOML table with checks; complains about leftovers (unknown keys)."""

    def __init__(self, d, prefix: str, nj: int = NJ, robot: str = DEFAULT_ROBOT):
        if not isinstance(d, dict):
            raise ScenarioError(f"{prefix or 'scenario'}: must be a table")
        self.d = dict(d)
        self.prefix = prefix
        self.nj = nj
        self.robot = robot
        self.used: set[str] = set()

    def key(self, k: str) -> str:
        return f"{self.prefix}.{k}" if self.prefix else k

    def has(self, k: str) -> bool:
        return k in self.d

    def raw(self, k: str, default=None):
        self.used.add(k)
        return self.d.get(k, default)

    def num(self, k, default, lo=None, hi=None, lo_open=False, integer=False):
        self.used.add(k)
        v = self.d.get(k, default)
        return _check_num(self.key(k), v, lo, hi, lo_open, integer)

    def vec(self, k, default, n=None, lo=None, hi=None, lo_open=False, what="joints"):
        """A number (every entry) or a list of n (default: the robot's NJ joints) numbers."""
        self.used.add(k)
        v = self.d.get(k, default)
        return _check_vec(self.key(k), v, self.nj if n is None else n, lo, hi, lo_open,
                          robot=self.robot if n is None or what == "base parameters" else None, what=what)

    def string(self, k, default, choices=None):
        self.used.add(k)
        v = self.d.get(k, default)
        if not isinstance(v, str):
            raise ScenarioError(f"{self.key(k)}: must be a string (got {v!r})")
        if choices is not None and v not in choices:
            raise ScenarioError(f"{self.key(k)}: must be one of {', '.join(choices)} (got {v!r})")
        return v

    def boolean(self, k, default):
        self.used.add(k)
        v = self.d.get(k, default)
        if not isinstance(v, bool):
            raise ScenarioError(f"{self.key(k)}: must be true or false (got {v!r})")
        return v

    def table(self, k):
        self.used.add(k)
        return self.d.get(k, {})

    def done(self):
        extra = sorted(set(self.d) - self.used)
        if extra:
            known = ", ".join(sorted(self.used))
            raise ScenarioError(f"{self.key(extra[0])}: unknown key (known here: {known})")


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _range_msg(key, v, lo, hi, lo_open):
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ScenarioError(f"{key}: must be {'>' if lo_open else '>='} {lo:g} (got {v:g})")
    if hi is not None and v > hi:
        raise ScenarioError(f"{key}: must be <= {hi:g} (got {v:g})")


def _check_num(key, v, lo=None, hi=None, lo_open=False, integer=False):
    if integer:
        if not isinstance(v, int) or isinstance(v, bool):
            raise ScenarioError(f"{key}: must be an integer (got {v!r})")
    elif not _is_num(v):
        raise ScenarioError(f"{key}: must be a number (got {v!r})")
    if not math.isfinite(v):
        raise ScenarioError(f"{key}: must be finite (got {v!r})")
    _range_msg(key, v, lo, hi, lo_open)
    return v if integer else float(v)


def _check_vec(key, v, n, lo=None, hi=None, lo_open=False, robot=None, what="joints"):
    if _is_num(v):
        v = [v] * n
    if not isinstance(v, (list, tuple, np.ndarray)) or len(v) != n:
        why = f" (robot {robot} has {n} {what})" if robot else ""
        got = f"{len(v)} values: {v!r}" if isinstance(v, (list, tuple, np.ndarray)) else repr(v)
        raise ScenarioError(f"{key}: must be a number or a list of {n} numbers{why} (got {got})")
    out = []
    for i, x in enumerate(v):
        out.append(_check_num(f"{key}[{i}]", x, lo, hi, lo_open))
    return np.array(out, dtype=float)


def _check_mat(key, v, lo=None, hi=None, nj=NJ, robot=DEFAULT_ROBOT):
    if not isinstance(v, (list, tuple)) or not v:
        raise ScenarioError(f"{key}: must be a list of lists of {nj} numbers (robot {robot} has {nj} joints)")
    return np.array([_check_vec(f"{key}[{i}]", r, nj, lo, hi, robot=robot) for i, r in enumerate(v)])


# ---------------------------------------------------------------------------------------------------- model
@dataclass
class Expect:
    """Pass/fail expectations checked by `thmb-harness run` (exit status 1 when one fails)."""

    modes: tuple = ("box",)
    detected_cycle: int | None = None
    isolated: str | None = None
    false_alarms: int | None = None
    latency_max: int | None = None
    tracking_error_max: float | None = None

    def any(self) -> bool:
        return any(x is not None for x in (self.detected_cycle, self.isolated, self.false_alarms,
                                           self.latency_max, self.tracking_error_max))


@dataclass
class Scenario:
    """A validated scenario (all defaults filled in). Build with load_scenario() / parse_scenario()."""

    name: str
    robot: str = DEFAULT_ROBOT
    description: str = ""
    duration_s: float = 2.0
    dt_s: float = 1e-3
    seed: int = 0
    trajectory: dict = field(default_factory=dict)
    kp: np.ndarray = None
    kd: np.ndarray = None
    substitution: bool = False
    param_error: str = "random"
    vertex: int = 0
    delta: np.ndarray | None = None
    box: np.ndarray | None = None
    param_seed: int = 0
    payload_kg: float = 0.0
    payload_point: np.ndarray | None = None
    payload_changes: list = field(default_factory=list)
    drop_products: bool = False
    substeps: int = 4
    gravity: float = -9.81
    friction_viscous: np.ndarray = None
    friction_coulomb: np.ndarray = None
    coulomb_vel: float = 1e-3
    initial_error_q: np.ndarray = None
    initial_error_qd: np.ndarray = None
    backend: str = "auto"
    jerk: bool = True
    encoder_res: np.ndarray | None = None
    tach_noise: np.ndarray | None = None
    noise_seed: int = 1
    faults: list = field(default_factory=list)
    monitor: dict = field(default_factory=dict)
    expect: Expect = field(default_factory=Expect)
    source: str | None = None

    # ---- derived
    @property
    def n_steps(self) -> int:
        """Number of monitor cycles: 0 .. n_steps-1 (t = k*dt < duration_s)."""
        return int(round(self.duration_s / self.dt_s))

    @property
    def nj(self) -> int:
        """Joints of the scenario's robot."""
        return robot_sizes(self.robot)[0]

    @property
    def np(self) -> int:
        """Base parameters of the scenario's robot."""
        return robot_sizes(self.robot)[1]

    @property
    def mode(self) -> str:
        m = self.monitor.get("mode", "box")
        if isinstance(m, str):
            return m
        return MODES[int(m)]

    def make_trajectory(self) -> tr.Trajectory:
        return build_trajectory(self.trajectory)

    def make_faults(self) -> list[Fault]:
        return [Fault(**f) for f in self.faults]

    def with_changes(self, **kw) -> "Scenario":
        """A deep copy with fields replaced (monitor=... merges into the [monitor] table)."""
        s = copy.deepcopy(self)
        mon = kw.pop("monitor", None)
        for k, v in kw.items():
            if not hasattr(s, k):
                raise AttributeError(k)
            setattr(s, k, v)
        if mon:
            s.monitor.update(mon)
        return s

    def with_mode(self, mode: str) -> "Scenario":
        if mode not in MODES:
            raise ScenarioError(f"monitor.mode: must be one of {', '.join(MODES)} (got {mode!r})")
        return self.with_changes(monitor={"mode": mode})

    def to_dict(self) -> dict:
        """The effective scenario as TOML-compatible data (the report stores it)."""
        def cv(x):
            if isinstance(x, np.ndarray):
                return x.tolist()
            return x
        d = {"name": self.name, "robot": self.robot, "description": self.description, "duration_s": self.duration_s, "dt_s": self.dt_s,
             "seed": self.seed, "trajectory": {k: cv(v) for k, v in self.trajectory.items()},
             "controller": {"kp": cv(self.kp), "kd": cv(self.kd), "substitution": self.substitution},
             "plant": {"param_error": self.param_error, "vertex": self.vertex, "delta": cv(self.delta),
                       "box": cv(self.box), "param_seed": self.param_seed, "payload_kg": self.payload_kg,
                       "payload_point": cv(self.payload_point), "drop_products": self.drop_products,
                       "substeps": self.substeps, "gravity": self.gravity,
                       "friction_viscous": cv(self.friction_viscous), "friction_coulomb": cv(self.friction_coulomb),
                       "coulomb_vel": self.coulomb_vel, "initial_error_q": cv(self.initial_error_q),
                       "initial_error_qd": cv(self.initial_error_qd), "backend": self.backend, "jerk": self.jerk},
             "sensors": {"encoder_res": cv(self.encoder_res), "tach_noise": cv(self.tach_noise),
                         "noise_seed": self.noise_seed},
             "faults": [dict(f) for f in self.faults],
             "payload_change": [dict(c) for c in self.payload_changes],
             "monitor": {k: cv(v) for k, v in self.monitor.items()}}
        if self.source:
            d["source"] = self.source
        return {k: v for k, v in d.items()}


# ---------------------------------------------------------------------------------------------------- trajectories
TRAJ_KINDS = ("sine", "multisine", "minjerk", "hold")


def trajectory_defaults(robot: str, kind: str) -> dict:
    """The default trajectory table of a kind for a robot: the paper's for the PUMA 560 joints 1-3, the same families
    scaled to the joint limits for any other arm (trajectory.named); hold: the sine's centre."""
    if robot == DEFAULT_ROBOT:
        named = {"sine": tr.PAPER_SINE, "multisine": tr.MULTISINE, "minjerk": tr.MINJERK}
    else:
        from .arm import arm

        named = arm(robot).trajectories()
    if kind == "hold":
        return {"kind": "hold", "position": [float(x) for x in named["sine"].offset]}
    return named[kind].describe()


def _parse_trajectory(d, nj: int = NJ, robot: str = DEFAULT_ROBOT) -> dict:
    t = _Table(d, "trajectory", nj, robot)
    kind = t.string("kind", "sine", TRAJ_KINDS)
    base = trajectory_defaults(robot, kind)
    out = {"kind": kind, "t0_s": t.num("t0_s", 0.0, lo=0.0, hi=1e4)}
    if kind == "sine":
        out["offset"] = t.vec("offset", base["offset"], lo=-math.pi, hi=math.pi).tolist()
        out["amplitude"] = t.vec("amplitude", base["amplitude"], lo=0.0, hi=math.pi).tolist()
        out["omega"] = t.vec("omega", base["omega"], lo=0.0, hi=100.0).tolist()
        out["phase"] = t.vec("phase", base["phase"], lo=-100.0, hi=100.0).tolist()
    elif kind == "multisine":
        out["offset"] = t.vec("offset", base["offset"], lo=-math.pi, hi=math.pi).tolist()
        t.used.update(("amplitude", "omega", "phase"))
        A = _check_mat("trajectory.amplitude", t.d.get("amplitude", base["amplitude"]), 0.0, math.pi, nj, robot)
        W = _check_mat("trajectory.omega", t.d.get("omega", base["omega"]), 0.0, 100.0, nj, robot)
        P = _check_mat("trajectory.phase", t.d.get("phase", base["phase"]), -100.0, 100.0, nj, robot)
        if not (A.shape == W.shape == P.shape):
            raise ScenarioError("trajectory.omega: amplitude, omega and phase need the same number of components")
        out.update(amplitude=A.tolist(), omega=W.tolist(), phase=P.tolist())
    elif kind == "minjerk":
        t.used.update(("waypoints", "durations"))
        Wp = _check_mat("trajectory.waypoints", t.d.get("waypoints", base["waypoints"]), -math.pi, math.pi, nj,
                        robot)
        if len(Wp) < 2:
            raise ScenarioError("trajectory.waypoints: needs at least 2 points")
        dur = t.d.get("durations", base["durations"])
        dur = _check_vec("trajectory.durations", dur, len(Wp) - 1, lo=0.0, lo_open=True, hi=1e3)
        out.update(waypoints=Wp.tolist(), durations=dur.tolist(), dwell=t.num("dwell", base["dwell"], 0.0, 1e3))
    else:
        out["position"] = t.vec("position", base["position"], lo=-math.pi, hi=math.pi).tolist()
    t.done()
    return out


def build_trajectory(d: dict) -> tr.Trajectory:
    kind = d["kind"]
    if kind == "sine":
        base = tr.Sine(d["offset"], d["amplitude"], d["omega"], d["phase"])
    elif kind == "multisine":
        base = tr.MultiSine(d["offset"], d["amplitude"], d["omega"], d["phase"])
    elif kind == "minjerk":
        base = tr.MinJerk(d["waypoints"], d["durations"], d.get("dwell", 0.0))
    elif kind == "hold":
        base = tr.Hold(d["position"])
    else:
        raise ScenarioError(f"trajectory.kind: unknown {kind!r}")
    t0 = float(d.get("t0_s", 0.0))
    return tr.Shifted(base, t0) if t0 else base


# ---------------------------------------------------------------------------------------------------- faults
def _parse_fault(d, i: int, duration: float, nj: int = NJ, robot: str = DEFAULT_ROBOT) -> dict:
    t = _Table(d, f"faults[{i}]", nj, robot)
    for k in ("joint", "sensor", "kind", "onset_s"):
        if not t.has(k):
            _missing(t, k)
    j = t.d["joint"]
    if isinstance(j, int) and not isinstance(j, bool) and not 1 <= j <= nj:
        raise ScenarioError(f"{t.key('joint')}: must be 1..{nj} (robot {robot} has {nj} joints) (got {j})")
    f = {"joint": t.num("joint", None, 1, nj, integer=True), "sensor": t.string("sensor", None, SENSORS),
         "kind": t.string("kind", None, KINDS), "onset_s": t.num("onset_s", None, lo=0.0)}
    if f["onset_s"] >= duration:
        raise ScenarioError(f"{t.key('onset_s')}: must be < duration_s = {duration:g} (got {f['onset_s']:g})")
    kind = f["kind"]
    if kind in ("bias", "drift", "noise", "intermittent", "gain"):
        if not t.has("size"):
            _missing(t, "size")
        lo = 0.0 if kind == "noise" else None
        f["size"] = t.num("size", None, lo=lo, hi=1e3)
        if kind == "gain" and f["size"] <= -1.0:
            raise ScenarioError(f"{t.key('size')}: must be > -1 (got {f['size']:g})")
    if kind == "stuck" and t.has("value"):
        f["value"] = t.num("value", None, -1e3, 1e3)
    if t.has("duration_s"):
        f["duration_s"] = t.num("duration_s", None, lo=0.0, lo_open=True, hi=1e4)
    if kind == "intermittent":
        f["period_s"] = t.num("period_s", 0.1, lo=0.0, lo_open=True, hi=1e3)
        f["on_s"] = t.num("on_s", 0.01, lo=0.0, lo_open=True, hi=f["period_s"])
    if kind == "noise":
        f["seed"] = t.num("seed", i + 100, lo=0, integer=True)
    t.done()
    return f


def _missing(t: _Table, k: str):
    raise ScenarioError(f"{t.key(k)}: required key missing")


# ---------------------------------------------------------------------------------------------------- monitor
def _parse_monitor(d, robot: str = DEFAULT_ROBOT) -> dict:
    if not isinstance(d, dict):
        raise ScenarioError("monitor: must be a table")
    fields_, ints = monitor_fields(robot)
    nj, npar = robot_sizes(robot)
    out = {}
    for k, v in d.items():
        key = f"monitor.{k}"
        if k not in fields_:
            raise ScenarioError(f"{key}: unknown key (thmb_config_t fields: {', '.join(fields_)})")
        n = fields_[k]
        if k == "mode":
            if isinstance(v, str):
                if v not in MODES:
                    raise ScenarioError(f"{key}: must be one of {', '.join(MODES)} (got {v!r})")
            elif not (isinstance(v, int) and not isinstance(v, bool) and 0 <= v < len(MODES)):
                raise ScenarioError(f"{key}: must be one of {', '.join(MODES)} (got {v!r})")
            else:
                v = MODES[v]
            out[k] = v
        elif k == "substitution":
            if not isinstance(v, bool):
                raise ScenarioError(f"{key}: must be true or false (got {v!r})")
            out[k] = v
        elif k in ints:
            out[k] = _check_num(key, v, 0, ints[k], integer=True)
        elif n == 1:
            out[k] = _check_num(key, v)
        else:
            what = "joints" if n == nj else ("base parameters" if n == npar else "entries")
            out[k] = _check_vec(key, v, n, robot=robot if what != "entries" else None, what=what).tolist()
    return out


def monitor_init_error(monitor: dict, robot: str | None = None) -> str | None:
    """None if thmb_init() accepts the [monitor] table, else the refusal message of its thmb_cfg_report_t:
    'monitor.<key>: <why, with the numbers>' (firmware.refusal_message(); needs the robot's libthmb)."""
    from . import firmware as fw

    cfg = fw.config_from_dict({k: (fw.MODES[v] if k == "mode" else v) for k, v in monitor.items()}, robot=robot)
    rep = fw.Monitor.init_report(cfg)
    if rep["status"] == 0:
        return None
    return fw.refusal_message(rep)


def _parse_payload_change(d, i: int, duration: float) -> dict:
    t = _Table(d, f"payload_change[{i}]")
    for k in ("at_s", "plant_kg", "monitor_kg"):
        if not t.has(k):
            _missing(t, k)
    c = {"at_s": t.num("at_s", None, lo=0.0), "plant_kg": t.num("plant_kg", None, lo=0.0, hi=1e3)}
    if c["at_s"] >= duration:
        raise ScenarioError(f"{t.key('at_s')}: must be < duration_s = {duration:g} (got {c['at_s']:g})")
    mk = t.vec("monitor_kg", None, n=2, lo=0.0, hi=1e3, what="bounds")
    if mk[0] > mk[1]:
        raise ScenarioError(f"{t.key('monitor_kg')}: must be [lo, hi] with lo <= hi (got {mk.tolist()})")
    c["monitor_kg"] = mk.tolist()
    c["hold_steps"] = t.num("hold_steps", 1, lo=0, hi=65535, integer=True)
    c["plant_delay_steps"] = t.num("plant_delay_steps", 0, lo=0, hi=65535, integer=True)
    t.done()
    return c


# ---------------------------------------------------------------------------------------------------- top level
def parse_scenario(d: dict, name: str | None = None, source: str | None = None, robot: str | None = None) -> Scenario:
    """Validates a scenario table (as tomllib.load returns it) and fills every default. ``robot`` (the command
    line's --robot) overrides the table's top-level ``robot`` key."""
    top = _Table(d, "")
    s = Scenario(name=top.string("name", name or "scenario"))
    s.robot = robot if robot is not None else top.string("robot", DEFAULT_ROBOT)
    top.used.add("robot")
    nj, npar = robot_sizes(s.robot)
    s.source = source
    s.description = top.string("description", "")
    s.duration_s = top.num("duration_s", 2.0, lo=0.0, lo_open=True, hi=3600.0)
    s.dt_s = top.num("dt_s", 1e-3, lo=1e-4, hi=2e-2)
    if abs(s.duration_s / s.dt_s - round(s.duration_s / s.dt_s)) > 1e-6:
        raise ScenarioError(f"duration_s: must be a whole number of steps dt_s = {s.dt_s:g} (got {s.duration_s:g})")
    s.seed = top.num("seed", 0, lo=0, integer=True)
    s.trajectory = _parse_trajectory(top.table("trajectory"), nj, s.robot)

    c = _Table(top.table("controller"), "controller", nj, s.robot)
    s.kp = c.vec("kp", 400.0, lo=0.0, lo_open=True, hi=1e6)
    s.kd = c.vec("kd", 40.0, lo=0.0, lo_open=True, hi=1e4)
    s.substitution = c.boolean("substitution", False)
    c.done()

    p = _Table(top.table("plant"), "plant", nj, s.robot)
    s.param_error = p.string("param_error", "random", ("zero", "random", "vertex", "explicit"))
    s.vertex = p.num("vertex", 0, 0, 2 ** npar - 1, integer=True)
    if s.param_error == "explicit":
        if not p.has("delta"):
            raise ScenarioError("plant.delta: required when param_error = \"explicit\"")
        s.delta = p.vec("delta", None, npar, -1.0, 1.0, what="base parameters")
    elif p.has("delta"):
        raise ScenarioError("plant.delta: only allowed with param_error = \"explicit\"")
    s.box = p.vec("box", None, npar, 0.0, 100.0, what="base parameters") if p.has("box") else None
    s.param_seed = p.num("param_seed", s.seed, lo=0, integer=True)
    s.payload_kg = p.num("payload_kg", 0.0, lo=0.0, hi=1e3)
    s.payload_point = p.vec("payload_point", robot_payload_point(s.robot), n=3, lo=-10.0, hi=10.0, what="coordinates")
    s.drop_products = p.boolean("drop_products", False)
    s.substeps = p.num("substeps", 4, 4, 256, integer=True)
    s.gravity = p.num("gravity", -9.81, -100.0, 100.0)
    s.friction_viscous = p.vec("friction_viscous", 0.0, lo=0.0, hi=1e3)
    s.friction_coulomb = p.vec("friction_coulomb", 0.0, lo=0.0, hi=1e3)
    s.coulomb_vel = p.num("coulomb_vel", 1e-3, lo=0.0, lo_open=True, hi=10.0)
    s.initial_error_q = p.vec("initial_error_q", 0.0, lo=-1.0, hi=1.0)
    s.initial_error_qd = p.vec("initial_error_qd", 0.0, lo=-10.0, hi=10.0)
    s.backend = p.string("backend", "auto", ("auto", "cpp", "python"))
    s.jerk = p.boolean("jerk", True)
    p.done()

    se = _Table(top.table("sensors"), "sensors", nj, s.robot)
    s.encoder_res = se.vec("encoder_res", None, lo=0.0, hi=0.1) if se.has("encoder_res") else None
    s.tach_noise = se.vec("tach_noise", None, lo=0.0, hi=10.0) if se.has("tach_noise") else None
    s.noise_seed = se.num("noise_seed", s.seed + 1, lo=0, integer=True)
    se.done()

    fl = top.raw("faults", [])
    if not isinstance(fl, list):
        raise ScenarioError("faults: must be an array of tables ([[faults]])")
    s.faults = [_parse_fault(f, i, s.duration_s, nj, s.robot) for i, f in enumerate(fl)]

    pc = top.raw("payload_change", [])
    if not isinstance(pc, list):
        raise ScenarioError("payload_change: must be an array of tables ([[payload_change]])")
    s.payload_changes = sorted((_parse_payload_change(c, i, s.duration_s) for i, c in enumerate(pc)),
                               key=lambda c: c["at_s"])

    s.monitor = _parse_monitor(top.table("monitor"), s.robot)
    if "substitution" in s.monitor and s.monitor["substitution"] != s.substitution:
        raise ScenarioError(f"monitor.substitution: must equal controller.substitution = "
                            f"{str(s.substitution).lower()} (the controller is what uses the validated values)")
    if "dt_s" in s.monitor and abs(s.monitor["dt_s"] - s.dt_s) > 1e-9 * s.dt_s:
        raise ScenarioError(f"monitor.dt_s: must equal dt_s = {s.dt_s:g} (the monitor runs every control step)")

    e = _Table(top.table("expect"), "expect")
    modes = e.raw("modes", ["box"])
    if not isinstance(modes, list) or not all(isinstance(m, str) and m in MODES for m in modes):
        raise ScenarioError(f"expect.modes: must be a list of {', '.join(MODES)} (got {modes!r})")
    s.expect = Expect(modes=tuple(modes))
    if e.has("detected_cycle"):
        s.expect.detected_cycle = e.num("detected_cycle", None, lo=0, integer=True)
    if e.has("isolated"):
        s.expect.isolated = e.string("isolated", None, ("encoder", "tacho", "none"))
    if e.has("false_alarms"):
        s.expect.false_alarms = e.num("false_alarms", None, lo=0, integer=True)
    if e.has("latency_max"):
        s.expect.latency_max = e.num("latency_max", None, lo=0, integer=True)
    if e.has("tracking_error_max"):
        s.expect.tracking_error_max = e.num("tracking_error_max", None, lo=0.0, lo_open=True)
    e.done()
    top.done()
    return s


def _strip_none(x):
    if isinstance(x, dict):
        return {k: _strip_none(v) for k, v in x.items() if v is not None}
    if isinstance(x, list):
        return [_strip_none(v) for v in x]
    return x


def scenario_from_dict(d: dict) -> Scenario:
    """A Scenario back from ``Scenario.to_dict()`` (as a report or a campaign file stores it): the same run."""
    d = _strip_none(dict(d))
    src = d.pop("source", None)
    return parse_scenario(d, name=d.get("name"), source=src)


def load_scenario(path: str | Path, robot: str | None = None) -> Scenario:
    """Reads and validates a scenario file. A bare name ("paper-fault-free") is looked up in host/scenarios/.
    ``robot`` (--robot) overrides the file's ``robot`` key."""
    p = Path(path)
    if not p.exists() and not p.suffix and (SCENARIO_DIR / f"{p}.toml").exists():
        p = SCENARIO_DIR / f"{p}.toml"
    try:
        with open(p, "rb") as f:
            d = tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: TOML syntax error: {e}") from None
    return parse_scenario(d, name=p.stem, source=str(p), robot=robot)
