"""ctypes view of the C core (firmware/include/*.h), loaded from the shared library that `make lib` builds.

The structure layouts mirror thmb.h field by field; `check_layout()` compares them with the sizes the
library itself reports, so a header change that is not mirrored here fails loudly at import time.
"""
from __future__ import annotations

import ctypes as C
import os
from pathlib import Path

NJ = 3
NP = 9

REPO = Path(__file__).resolve().parents[2]


def _default_lib_path() -> Path:
    env = os.environ.get("THMB_LIB")
    if env:
        return Path(env)
    return REPO / "build" / "host" / "libthmb.so"


f3 = C.c_float * NJ
f9 = C.c_float * NP
b3 = C.c_bool * NJ


class Trig(C.Structure):
    # the PUMA-3's thmb_trig_t {s[2], c[2], sa[1], ca[1]} (robots/puma560/gen/thmb_robot.h) under its angle names
    _fields_ = [(n, C.c_float) for n in ("s2", "s3", "c2", "c3", "s23", "c23")]


class Config(C.Structure):
    _fields_ = [
        ("dt_s", C.c_float),
        ("kp", f3),
        ("kd", f3),
        ("p_est", f9),
        ("dp", f9),
        ("enc_res_rad", f3),
        ("tach_noise", f3),
        ("tau_margin", f3),
        ("jerk_bound", f3),
        ("q_limit", f3),
        ("qd_limit", f3),
        ("qdd_limit", f3),
        ("fixed_pos", f3),
        ("fixed_vel", f3),
        ("tau_margin_acc", f3),
        ("tau_margin_vel2", f3),
        ("dp_rel", f9),
        ("payload_min_kg", C.c_float),
        ("payload_max_kg", C.c_float),
        ("payload_point", C.c_float * 3),
        ("payload_com", C.c_float * 3),
        ("budget_cycles", C.c_uint32),
        ("window_steps", C.c_uint16),
        ("mode", C.c_uint8),
        ("persist_k", C.c_uint8),
        ("persist_n", C.c_uint8),
        ("substitution", C.c_bool),
        ("qdd_max", f3),
        ("gap_max", C.c_uint16),
        ("pending_max", C.c_uint16),
        ("curv_steps", C.c_uint16),
    ]


class Input(C.Structure):
    _fields_ = [
        ("cycle", C.c_uint32),
        ("q_des", f3),
        ("qd_des", f3),
        ("qdd_des", f3),
        ("q_enc", f3),
        ("qd_tach", f3),
        ("enc_valid", b3),
        ("tach_valid", b3),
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


class Output(C.Structure):
    _fields_ = [("cycle", C.c_uint32), ("flags", C.c_uint32), ("joint", JointOut * NJ)]


SAMPLE_REASONS = 5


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


class CfgReport(C.Structure):
    """thmb_cfg_report_t: why thmb_init_report() / thmb_update_box() refused."""

    _fields_ = [
        ("key", C.c_char_p),
        ("value", C.c_float),
        ("limit", C.c_float),
        ("q", f3),
        ("status", C.c_int32),
        ("index", C.c_int16),
        ("joint", C.c_int8),
        ("param", C.c_int8),
        ("reason", C.c_uint8),
    ]


class BoxSpec(C.Structure):
    """thmb_box_spec_t: the uncertainty thmb_update_box() changes."""

    _fields_ = [
        ("dp", f9),
        ("dp_rel", f9),
        ("payload_min_kg", C.c_float),
        ("payload_max_kg", C.c_float),
    ]


_lib = None


def lib(path: str | os.PathLike | None = None) -> C.CDLL:
    """Load (once) and return the C library with argument types declared."""
    global _lib
    if _lib is not None and path is None:
        return _lib
    p = Path(path) if path else _default_lib_path()
    if not p.exists():
        raise FileNotFoundError(f"{p} not found: run `make lib` first")
    L = C.CDLL(str(p))
    fp = C.POINTER(C.c_float)
    L.thmb_status_name.restype = C.c_char_p
    L.thmb_status_name.argtypes = [C.c_int]
    L.thmb_model_param_name.restype = C.c_char_p
    L.thmb_model_param_name.argtypes = [C.c_int]
    L.thmb_model_xparam_name.restype = C.c_char_p
    L.thmb_model_xparam_name.argtypes = [C.c_int]
    for name, args in {
        "thmb_model_trig": [fp, C.POINTER(Trig)],
        "thmb_model_regressor": [C.POINTER(Trig), fp, fp, fp],
        "thmb_model_inertia": [C.POINTER(Trig), fp, fp],
        "thmb_model_bias": [C.POINTER(Trig), fp, fp, fp],
        "thmb_model_torque": [C.POINTER(Trig), fp, fp, fp, fp],
        "thmb_ldlt_solve": [fp, fp, C.c_int, fp],
        "thmb_init": [C.c_void_p, C.POINTER(Config)],
        "thmb_init_report": [C.c_void_p, C.POINTER(Config), C.POINTER(CfgReport)],
        "thmb_update_box": [C.c_void_p, C.POINTER(BoxSpec), C.c_uint16, C.POINTER(CfgReport)],
        "thmb_update_payload": [C.c_void_p, C.c_float, C.c_float, C.c_uint16, C.POINTER(CfgReport)],
        "thmb_step": [C.c_void_p, C.POINTER(Input), C.POINTER(Output)],
        "thmb_note_cost": [C.c_void_p, C.c_uint32, C.POINTER(Output)],
        "thmb_reset": [C.c_void_p],
        "thmb_get_diag": [C.c_void_p, C.POINTER(Diag)],
        "thmb_forcing_bound": [C.POINTER(Config), fp, fp, fp, fp, fp],
    }.items():
        fn = getattr(L, name)
        fn.argtypes = args
        fn.restype = C.c_int
    L.thmb_config_default.argtypes = [C.POINTER(Config)]
    L.thmb_config_default.restype = None
    L.thmb_config_set_uncertainty.argtypes = [C.POINTER(Config), C.c_float, C.c_float]
    L.thmb_config_set_uncertainty.restype = None
    L.thmb_sizeof.argtypes = [C.c_int]
    L.thmb_sizeof.restype = C.c_size_t
    _check_layout(L)
    if path is None:
        _lib = L
    return L


# Index passed to thmb_sizeof() (firmware/core/thmb_sizeof.c) -> ctypes type mirrored here.
_SIZED = {0: Config, 1: Input, 2: Output, 3: Diag, 4: Trig, 6: CfgReport, 7: BoxSpec}


def _check_layout(L: C.CDLL) -> None:
    for idx, ty in _SIZED.items():
        c_size = L.thmb_sizeof(idx)
        if c_size != C.sizeof(ty):
            raise ImportError(f"layout mismatch for {ty.__name__}: C {c_size} B, ctypes {C.sizeof(ty)} B")


def sizeof_monitor() -> int:
    """sizeof(thmb_t) as compiled."""
    return int(lib().thmb_sizeof(5))
