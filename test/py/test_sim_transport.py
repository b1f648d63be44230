"""The transport interface: MonitorInput/MonitorOutput cover thmb_input_t/thmb_output_t, and the in-process
transport's three paths (step, step_record, step_addr) give identical outputs."""
import dataclasses

import numpy as np
import pytest

from thmb_host import _clib
from thmb_host.runner import monitor_config
from thmb_host.scenario import parse_scenario
from thmb_host.transport import (INPUT_DTYPE, OUTPUT_DTYPE, InProcessTransport, MonitorInput, MonitorOutput,
                                 Transport, TransportError)


def test_dataclasses_cover_the_c_structs():
    names = {f.name for f in dataclasses.fields(MonitorOutput)}
    for n, _ in _clib.ChannelOut._fields_:
        assert f"enc_{n}" in names and f"tach_{n}" in names
    for n, _ in _clib.JointOut._fields_:
        if n not in ("enc", "tach"):
            assert n in names, n
    assert {"cycle", "status", "flags"} <= names
    assert [f.name for f in dataclasses.fields(MonitorInput)] == [n for n, _ in _clib.Input._fields_]
    assert INPUT_DTYPE.itemsize == _clib.C.sizeof(_clib.Input)
    assert OUTPUT_DTYPE.itemsize == _clib.C.sizeof(_clib.Output)


def _inputs(n=300):
    rng = np.random.default_rng(1)
    t = np.arange(n) * 1e-3
    q = np.stack([0.8 * np.sin(1.5 * t), 0.3 + 0.5 * np.sin(2 * t), -0.5 + 0.6 * np.sin(2.5 * t)], 1)
    qd = np.stack([1.2 * np.cos(1.5 * t), 1.0 * np.cos(2 * t), 1.5 * np.cos(2.5 * t)], 1)
    qdd = np.stack([-1.8 * np.sin(1.5 * t), -2.0 * np.sin(2 * t), -3.75 * np.sin(2.5 * t)], 1)
    out = []
    for k in range(n):
        out.append(MonitorInput(k, q[k], qd[k], qdd[k], np.round(q[k] / 1e-4) * 1e-4,
                                qd[k] + rng.uniform(-5e-4, 5e-4, 3), np.ones(3, bool), np.ones(3, bool)))
    return out


def test_three_paths_agree():
    cfg = monitor_config(parse_scenario({}))
    ins = _inputs()
    a, b, c = InProcessTransport(), InProcessTransport(), InProcessTransport()
    for t in (a, b, c):
        t.start(cfg)
    raw_in = np.zeros(1, INPUT_DTYPE)
    rb = np.zeros(1, OUTPUT_DTYPE)
    rc = np.zeros(1, OUTPUT_DTYPE)
    for inp in ins:
        oa = a.step(inp)
        inp.to_record(raw_in[0])
        sb = b.step_record(raw_in[0], rb[0])
        sc = c.step_addr(raw_in.ctypes.data, rc.ctypes.data)
        assert oa.status == sb == sc
        ob = MonitorOutput.from_record(rb[0], sb)
        assert rb.tobytes() == rc.tobytes()
        for f in dataclasses.fields(MonitorOutput):
            va, vb = getattr(oa, f.name), getattr(ob, f.name)
            assert np.array_equal(va, vb, equal_nan=True), f.name
    for t in (a, b, c):
        t.close()


def test_record_round_trip():
    inp = _inputs(3)[2]
    back = MonitorInput.from_record(inp.to_record())
    for f in dataclasses.fields(MonitorInput):
        assert np.allclose(np.asarray(getattr(back, f.name), float), np.asarray(getattr(inp, f.name), float),
                           atol=1e-6)
    rec = np.zeros((), OUTPUT_DTYPE)
    rec["joint"]["enc"]["residual"] = [1, 2, 3]
    rec["joint"]["isolation"] = [0, 2, 3]
    o = MonitorOutput.from_record(rec, 0)
    assert list(o.enc_residual) == [1, 2, 3] and list(o.isolation) == [0, 2, 3]
    assert o.to_record().tobytes() == rec.tobytes()


def test_start_errors():
    t = InProcessTransport()
    with pytest.raises(TransportError):
        t.step(_inputs(1)[0])
    with pytest.raises(TransportError, match="unknown monitor config key"):
        t.start({"kpp": 1})
    from thmb_host.firmware import ThmbError

    cfg = monitor_config(parse_scenario({}))
    cfg["dt_s"] = 1.0
    with pytest.raises(ThmbError, match="THMB_ERR_CFG_DT"):
        t.start(cfg)


def test_base_class_default_fast_path():
    class Echo(Transport):
        def start(self, monitor_config):
            pass

        def step(self, inp):
            z = np.zeros(3, np.float32)
            kw = {f.name: z for f in dataclasses.fields(MonitorOutput) if f.name not in ("cycle", "status", "flags")}
            kw["enc_residual"] = (np.asarray(inp.q_des) - np.asarray(inp.q_enc)).astype(np.float32)
            return MonitorOutput(cycle=inp.cycle, status=31, flags=5, **kw)

    raw_in = _inputs(2)[1].to_record()
    rec = np.zeros((), OUTPUT_DTYPE)
    assert Echo().step_record(raw_in, rec) == 31
    assert rec["cycle"] == 1 and rec["flags"] == 5
    assert np.allclose(rec["joint"]["enc"]["residual"], raw_in["q_des"] - raw_in["q_enc"])
