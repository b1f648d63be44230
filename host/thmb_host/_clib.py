"""ctypes view of the C core (firmware/include/*.h), loaded from the shared library that `make lib` builds.

The core is compiled for one robot (``make ROBOT=<name> lib``; docs/robots.md): THMB_NJ joints and THMB_NP base
parameters come from the robot's generated header, so the public structures have robot-dependent sizes. A
:class:`Binding` holds the library of one robot and the ctypes mirrors of its structures, laid out for its NJ and
NP; ``binding("ur5")`` finds, checks and caches it. The module-level names (``NJ``, ``NP``, ``Config``,
``Input``, ``Output``, ``Diag``, ``Trig``, ``lib()``) are those of the default robot (puma560), for the callers
that only ever serve the PUMA (the CAN transport, the frame tests).

The structure layouts mirror thmb.h field by field; ``Binding.check_layout()`` compares them with the sizes the
library itself reports, and the library must say which robot it was built for, so a header change that is not
mirrored here, or the library of another robot, fails loudly when the library is loaded.

Where the library of a robot is looked for (robot-build.md): ``$THMB_LIB`` when that library was built for the
robot asked for, else the build folder (``build/host/libthmb.so`` for the default robot, ``build/<robot>/host/``
otherwise); when it is absent there or older than one of its sources (as ``make -q`` sees it; also when
``$THMB_LIB`` names it), ``make ROBOT=<robot> lib`` builds it (one clear error if that fails).
"""
from __future__ import annotations

import ctypes as C
import json
import os
import subprocess
from functools import lru_cache
from pathlib import Path

from . import DEFAULT_ROBOT

REPO = Path(__file__).resolve().parents[2]
SAMPLE_REASONS = 5
PUMA_NX = 4

# ---- structure specifications: (field, ctype, count), count "nj" / "np" / an int / None (a scalar) -------------
CONFIG_SPEC = [
    ("dt_s", C.c_float, None),
    ("kp", C.c_float, "nj"),
    ("kd", C.c_float, "nj"),
    ("p_est", C.c_float, "np"),
    ("dp", C.c_float, "np"),
    ("enc_res_rad", C.c_float, "nj"),
    ("tach_noise", C.c_float, "nj"),
    ("tau_margin", C.c_float, "nj"),
    ("jerk_bound", C.c_float, "nj"),
    ("q_limit", C.c_float, "nj"),
    ("qd_limit", C.c_float, "nj"),
    ("qdd_limit", C.c_float, "nj"),
    ("fixed_pos", C.c_float, "nj"),
    ("fixed_vel", C.c_float, "nj"),
    ("tau_margin_acc", C.c_float, "nj"),
    ("tau_margin_vel2", C.c_float, "nj"),
    ("dp_rel", C.c_float, "np"),
    ("payload_min_kg", C.c_float, None),
    ("payload_max_kg", C.c_float, None),
    ("payload_point", C.c_float, 3),
    ("payload_com", C.c_float, 3),
    ("budget_cycles", C.c_uint32, None),
    ("window_steps", C.c_uint16, None),
    ("mode", C.c_uint8, None),
    ("persist_k", C.c_uint8, None),
    ("persist_n", C.c_uint8, None),
    ("substitution", C.c_bool, None),
    ("qdd_max", C.c_float, "nj"),
    ("gap_max", C.c_uint16, None),
    ("pending_max", C.c_uint16, None),
    ("curv_steps", C.c_uint16, None),
]
INPUT_SPEC = [
    ("cycle", C.c_uint32, None),
    ("q_des", C.c_float, "nj"),
    ("qd_des", C.c_float, "nj"),
    ("qdd_des", C.c_float, "nj"),
    ("q_enc", C.c_float, "nj"),
    ("qd_tach", C.c_float, "nj"),
    ("enc_valid", C.c_bool, "nj"),
    ("tach_valid", C.c_bool, "nj"),
]
#: thmb_cfg_report_t: why thmb_init_report() / thmb_update_box() refused.
CFG_REPORT_SPEC = [
    ("key", C.c_char_p, None),
    ("value", C.c_float, None),
    ("limit", C.c_float, None),
    ("q", C.c_float, "nj"),
    ("status", C.c_int32, None),
    ("index", C.c_int16, None),
    ("joint", C.c_int8, None),
    ("param", C.c_int8, None),
    ("reason", C.c_uint8, None),
]
#: thmb_box_spec_t: the uncertainty thmb_update_box() changes.
BOX_SPEC_SPEC = [
    ("dp", C.c_float, "np"),
    ("dp_rel", C.c_float, "np"),
    ("payload_min_kg", C.c_float, None),
    ("payload_max_kg", C.c_float, None),
]


class ChannelOut(C.Structure):
    _fields_ = [
        ("residual", C.c_float),
        ("lo", C.c_float),
        ("hi", C.c_float),
        ("ratio", C.c_float),
        ("tests", C.c_uint8),
        ("sample", C.c_uint8),
        ("checked", C.c_bool),
        ("fault", C.c_bool),
    ]


class JointOut(C.Structure):
    _fields_ = [
        ("enc", ChannelOut),
        ("tach", ChannelOut),
        ("q_valid", C.c_float),
        ("qd_valid", C.c_float),
        ("q_unc", C.c_float),
        ("qd_unc", C.c_float),
        ("u", C.c_float),
        ("f_bound", C.c_float),
        ("jerk", C.c_float),
        ("isolation", C.c_uint8),
        ("lost", C.c_bool),
    ]


class Diag(C.Structure):
    _fields_ = [
        ("steps", C.c_uint32),
        ("rejected", C.c_uint32 * SAMPLE_REASONS),
        ("cycle_gaps", C.c_uint32),
        ("cycle_repeats", C.c_uint32),
        ("desired_rejected", C.c_uint32),
        ("detections", C.c_uint32),
        ("model_fallbacks", C.c_uint32),
        ("cost_last", C.c_uint32),
        ("cost_worst", C.c_uint32),
        ("overruns", C.c_uint32),
        ("wide_bounds", C.c_uint32),
        ("box_updates", C.c_uint32),
    ]


class BindingError(ImportError):
    """The library of a robot is missing, cannot be built, or was built for another robot or layout."""


def _fields(spec, nj: int, np_: int) -> list:
    out = []
    for name, ty, n in spec:
        k = {"nj": nj, "np": np_}.get(n, n) if isinstance(n, str) else n
        out.append((name, ty if k is None else ty * k))
    return out


def field_dims(spec=None) -> dict:
    """{config field: None (scalar) | "nj" | "np" | int}: the shape of every thmb_config_t field, by meaning."""
    return {name: n for name, _, n in (spec or CONFIG_SPEC)}


def robot_sizes(robot: str) -> dict:
    """nj, np, ntrig, nang of a shipped or user robot, from its generated robots/<robot>/gen/robot.json."""
    p = REPO / "robots" / robot / "gen" / "robot.json"
    if not p.exists():
        known = sorted(d.name for d in (REPO / "robots").iterdir() if (d / "robot.toml").exists())
        raise BindingError(f"robot {robot!r}: no {p.relative_to(REPO)} (robots here: {', '.join(known)}; a new arm: "
                           "tools/gen_robot.py robots/<name>)")
    g = json.loads(p.read_text())
    # nx: out-of-span payload columns (issue 14); the PUMA-only core has 4 (MX3, XY3, XZ3, YZ3), a robot.json that
    # does not say has none
    nx = int(g.get("nx", PUMA_NX if robot == DEFAULT_ROBOT else 0))
    return {"nj": int(g["nj"]), "np": int(g["np"]), "nx": nx, "ntrig": int(g["ntrig"]), "nang": int(g["nang"])}


def build_dir(robot: str) -> Path:
    """The build folder of a robot's host library (robot-build.md): build/host, or build/<robot>/host."""
    return REPO / "build" / ("host" if robot == DEFAULT_ROBOT else f"{robot}/host")


class Binding:
    """The C library of one robot, with ctypes mirrors of its public structures (``Config``, ``Input``, ``Output``,
    ``Diag``, ``Trig``; ``nj``, ``np``). Every structure class carries ``_thmb = self``, so a Config knows which
    library it belongs to. Build with :func:`binding` (cached per robot) or ``Binding(robot, path)``."""

    def __init__(self, robot: str, path: str | os.PathLike | None = None):
        sz = robot_sizes(robot)
        self.robot = robot
        self.nj, self.np, self.nx = sz["nj"], sz["np"], sz["nx"]
        self.ntrig, self.nang = sz["ntrig"], sz["nang"]
        self.Config = self._struct("Config", _fields(CONFIG_SPEC, self.nj, self.np))
        self.Input = self._struct("Input", _fields(INPUT_SPEC, self.nj, self.np))
        self.CfgReport = self._struct("CfgReport", _fields(CFG_REPORT_SPEC, self.nj, self.np))
        self.BoxSpec = self._struct("BoxSpec", _fields(BOX_SPEC_SPEC, self.nj, self.np))
        self.Output = self._struct("Output", [("cycle", C.c_uint32), ("flags", C.c_uint32),
                                              ("joint", JointOut * self.nj)])
        self.Diag = Diag
        trig = [("s", C.c_float * self.ntrig), ("c", C.c_float * self.ntrig)]
        if self.nang:
            trig += [("sa", C.c_float * self.nang), ("ca", C.c_float * self.nang)]
        self.Trig = self._struct("Trig", trig)
        self.path = Path(path) if path is not None else None
        self._L = None
        self._error: BindingError | None = None

    def _struct(self, name: str, fields: list):
        return type(name, (C.Structure,), {"_fields_": fields, "_thmb": self,
                                           "__module__": __name__, "__qualname__": f"{name}[{self.robot}]"})

    # ---- the library
    @property
    def L(self) -> C.CDLL:
        """The loaded library (found, built when absent, checked on first use)."""
        if self._L is None:
            if self._error is not None:          # found missing once: the same error, without another make
                raise BindingError(str(self._error))
            try:
                self._L = self._load(self.path or find_library(self.robot))
            except BindingError as e:
                self._error = e
                raise
        return self._L

    def _load(self, p: Path) -> C.CDLL:
        if not p.exists():
            raise BindingError(f"{p} not found: run `make ROBOT={self.robot} lib` first")
        L = C.CDLL(str(p))
        got = library_robot(L)
        if got is None and self.robot != DEFAULT_ROBOT:
            raise BindingError(f"{p}: a core without thmb_robot_name(), i.e. built only for {DEFAULT_ROBOT} (NJ 3); "
                               f"robot {self.robot!r} needs the generic core: `make ROBOT={self.robot} lib`")
        if got is not None and got != self.robot:
            raise BindingError(f"{p} was built for robot {got!r}, not {self.robot!r}: `make ROBOT={self.robot} lib` "
                               f"(or point THMB_LIB at that robot's library)")
        fp = C.POINTER(C.c_float)
        L.thmb_status_name.restype = C.c_char_p
        L.thmb_status_name.argtypes = [C.c_int]
        L.thmb_model_param_name.restype = C.c_char_p
        L.thmb_model_param_name.argtypes = [C.c_int]
        if hasattr(L, "thmb_model_xparam_name"):
            L.thmb_model_xparam_name.restype = C.c_char_p
            L.thmb_model_xparam_name.argtypes = [C.c_int]
        T, Cf, R = C.POINTER(self.Trig), C.POINTER(self.Config), C.POINTER(self.CfgReport)
        for name, args in {
            "thmb_model_trig": [fp, T],
            "thmb_model_regressor": [T, fp, fp, fp],
            "thmb_model_inertia": [T, fp, fp],
            "thmb_model_bias": [T, fp, fp, fp],
            "thmb_model_torque": [T, fp, fp, fp, fp],
            "thmb_init": [C.c_void_p, Cf],
            "thmb_init_report": [C.c_void_p, Cf, R],
            "thmb_update_box": [C.c_void_p, C.POINTER(self.BoxSpec), C.c_uint16, R],
            "thmb_update_payload": [C.c_void_p, C.c_float, C.c_float, C.c_uint16, R],
            "thmb_step": [C.c_void_p, C.POINTER(self.Input), C.POINTER(self.Output)],
            "thmb_note_cost": [C.c_void_p, C.c_uint32, C.POINTER(self.Output)],
            "thmb_reset": [C.c_void_p],
            "thmb_get_diag": [C.c_void_p, C.POINTER(Diag)],
            "thmb_forcing_bound": [Cf, fp, fp, fp, fp, fp],
        }.items():
            fn = getattr(L, name)
            fn.argtypes = args
            fn.restype = C.c_int
        for name in ("thmb_ldlt3_solve", "thmb_ldlt_solve"):   # the PUMA-only core's 3x3, the generic core's NxN
            if hasattr(L, name):
                getattr(L, name).argtypes = [fp, fp, C.c_int, fp]
                getattr(L, name).restype = C.c_int
        L.thmb_config_default.argtypes = [Cf]
        L.thmb_config_default.restype = None
        L.thmb_config_set_uncertainty.argtypes = [Cf, C.c_float, C.c_float]
        L.thmb_config_set_uncertainty.restype = None
        L.thmb_sizeof.argtypes = [C.c_int]
        L.thmb_sizeof.restype = C.c_size_t
        self.check_layout(L, p)
        return L

    def check_layout(self, L: C.CDLL, where="") -> None:
        """The sizes the library reports (thmb_sizeof) against the ctypes mirrors."""
        for idx, ty in ((0, self.Config), (1, self.Input), (2, self.Output), (3, self.Diag), (4, self.Trig),
                        (6, self.CfgReport), (7, self.BoxSpec)):
            c_size = L.thmb_sizeof(idx)
            if c_size != C.sizeof(ty):
                raise BindingError(f"{where}: layout mismatch for {ty.__name__} (robot {self.robot}): C {c_size} B, "
                                   f"ctypes {C.sizeof(ty)} B")

    def sizeof_monitor(self) -> int:
        """sizeof(thmb_t) as compiled."""
        return int(self.L.thmb_sizeof(5))

    def __repr__(self):
        return f"Binding({self.robot!r}, nj={self.nj}, np={self.np})"


def library_robot(L: C.CDLL) -> str | None:
    """The robot a loaded library was built for (thmb_robot_name()), or None for the PUMA-only core."""
    fn = getattr(L, "thmb_robot_name", None)
    if fn is None:
        return None
    fn.argtypes = []
    fn.restype = C.c_char_p
    return fn().decode()


def _robot_of_file(p: Path) -> str | None:
    try:
        return library_robot(C.CDLL(str(p))) or DEFAULT_ROBOT
    except OSError:
        return None


def library_is_current(robot: str) -> bool:
    """Whether make finds the robot's library up to date with every one of its sources (``make -q ROBOT=<robot>
    lib``: mk/core.mk's own prerequisites, a few ms). Without make the library found is taken as it is."""
    cmd = ["make", "-q", "--no-print-directory", "-C", str(REPO), f"ROBOT={robot}", "lib"]
    try:
        return subprocess.run(cmd, capture_output=True).returncode == 0
    except OSError:
        return True


def _make_lib(robot: str, why: str) -> None:
    """``make ROBOT=<robot> lib``, one process at a time (the workers of a campaign may all ask at once)."""
    import fcntl

    cmd = ["make", "--no-print-directory", "-C", str(REPO), f"ROBOT={robot}", "lib"]
    (REPO / "build").mkdir(exist_ok=True)
    with open(REPO / "build" / ".lib.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        tail = (r.stdout + r.stderr).strip().splitlines()[-3:]
        raise BindingError(f"robot {robot}: {why}, and `make ROBOT={robot} lib` failed: " + " | ".join(tail))


def find_library(robot: str) -> Path:
    """The library of a robot: $THMB_LIB if it was built for that robot, else the build folder's; the build folder's
    (named by $THMB_LIB or not) is built or rebuilt with ``make ROBOT=<robot> lib`` when it is absent or older than one
    of its sources (BindingError with make's last lines if that fails: a stale library is never loaded in silence)."""
    env = os.environ.get("THMB_LIB")
    p = build_dir(robot) / "libthmb.so"
    rel = p.relative_to(REPO) if p.is_relative_to(REPO) else p
    if env and Path(env).exists() and Path(env).resolve() != p.resolve() and _robot_of_file(Path(env)) == robot:
        return Path(env)  # a library of the user's own build (a sanitizer build, another tree): taken as it is
    if p.exists():
        if library_is_current(robot):
            return p
        _make_lib(robot, f"{rel} is older than its sources")
        return p
    _make_lib(robot, "no C monitor library")
    if not p.exists():
        raise BindingError(f"robot {robot}: no C monitor library: `make ROBOT={robot} lib` did not produce "
                           f"{rel} (this core builds only {DEFAULT_ROBOT})")
    return p


_BINDINGS: dict = {}


def binding(robot: str | None = None) -> Binding:
    """The (cached) binding of a robot (default: puma560)."""
    robot = robot or DEFAULT_ROBOT
    b = _BINDINGS.get(robot)
    if b is None:
        b = _BINDINGS[robot] = Binding(robot)
    return b


def binding_of(obj) -> Binding:
    """The binding a ctypes structure (instance or class) of this module belongs to."""
    ty = obj if isinstance(obj, type) else type(obj)
    b = getattr(ty, "_thmb", None)
    if b is None:
        raise TypeError(f"{ty.__name__} is not a structure of a thmb binding")
    return b


@lru_cache(maxsize=None)
def _default() -> Binding:
    return binding(DEFAULT_ROBOT)


# ---- the default robot's names (PUMA 560 joints 1-3), for callers that serve only it -----------------------------
_D = _default()
NJ = _D.nj
NP = _D.np
Config = _D.Config
Input = _D.Input
Output = _D.Output
Trig = _D.Trig
CfgReport = _D.CfgReport
BoxSpec = _D.BoxSpec


def lib(path: str | os.PathLike | None = None) -> C.CDLL:
    """Load (once) and return the default robot's C library with argument types declared (path: another file,
    loaded and checked but not cached)."""
    if path is None:
        return _D.L
    return Binding(DEFAULT_ROBOT, path).L


def sizeof_monitor() -> int:
    """sizeof(thmb_t) of the default robot's library."""
    return _D.sizeof_monitor()
