"""Sensors and faults: each fault kind changes only what its sensor reports, exactly as specified."""
import math

import numpy as np
import pytest

from thmb_host.faults import KINDS, Fault, onset_cycle
from thmb_host.sensors import Encoder, Tachometer

DT = 1e-3
N = 400


def healthy():
    t = np.arange(N) * DT
    return 0.3 + 0.5 * np.sin(2.0 * t), t


def test_onset_convention_matches_the_paper():
    assert onset_cycle(1.3, 1e-3) == 1301          # fails at 1.3 s, first faulty sample t = 1.301 s
    assert onset_cycle(0.0, 1e-3) == 1
    assert onset_cycle(0.2005, 1e-3) == 201
    assert onset_cycle(1.3, 5e-4) == 2601


def test_encoder_quantises_within_half_lsb():
    e = Encoder(1e-4)
    q = np.random.default_rng(0).uniform(-3, 3, (1000, 3))
    r = e.read(q)
    assert np.abs(r - q).max() <= 0.5e-4 + 1e-15
    assert np.allclose(np.round(r / 1e-4), r / 1e-4, atol=1e-6)
    assert np.array_equal(Encoder(0.0).read(q), q)


def test_tachometer_noise_bounded_and_seeded():
    a = Tachometer(5e-4, seed=7).noise(5000)
    b = Tachometer(5e-4, seed=7).noise(5000)
    c = Tachometer(5e-4, seed=8).noise(5000)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.abs(a).max() <= 5e-4 and np.abs(a).max() > 4.9e-4      # uniform over the whole band
    assert abs(a.mean()) < 2e-5


def fault(kind, **kw):
    return Fault(joint=2, sensor="encoder", kind=kind, onset_s=0.1, **kw)


def test_every_kind_is_covered():
    assert set(KINDS) == {"stuck", "zero", "dropout", "bias", "gain", "drift", "noise", "intermittent"}


@pytest.mark.parametrize("kind", KINDS)
def test_healthy_before_onset(kind):
    r, _ = healthy()
    f = fault(kind, size=0.01)
    out, valid = f.series(r, DT)
    k0 = onset_cycle(0.1, DT)
    assert k0 == 101
    assert np.array_equal(out[:k0], r[:k0]) and valid[:k0].all()


def test_stuck_holds_last_healthy_value():
    r, _ = healthy()
    out, valid = fault("stuck").series(r, DT)
    assert np.all(out[101:] == r[100]) and valid.all()
    out, _ = fault("stuck", value=1.5).series(r, DT)
    assert np.all(out[101:] == 1.5)


def test_zero_and_dropout():
    r, _ = healthy()
    out, valid = fault("zero").series(r, DT)
    assert np.all(out[101:] == 0.0) and valid.all()
    out, valid = fault("dropout").series(r, DT)
    assert np.all(np.isnan(out[101:])) and not valid[101:].any() and valid[:101].all()


def test_bias_gain_drift():
    r, t = healthy()
    out, _ = fault("bias", size=2e-3).series(r, DT)
    assert np.allclose(out[101:] - r[101:], 2e-3, rtol=0, atol=1e-15)
    out, _ = fault("gain", size=0.05).series(r, DT)
    assert np.allclose(out[101:], 1.05 * r[101:], rtol=1e-15, atol=0)
    out, _ = fault("drift", size=0.02).series(r, DT)
    assert np.allclose(out[101:] - r[101:], 0.02 * (t[101:] - 0.1), rtol=1e-9, atol=1e-16)
    assert out[101] - r[101] == pytest.approx(0.02 * 0.001)


def test_noise_burst_bounded_seeded_and_ends():
    r, _ = healthy()
    f = fault("noise", size=3e-3, duration_s=0.05, seed=4)
    out, _ = f.series(r, DT)
    d = out - r
    burst = slice(101, onset_cycle(0.15, DT))
    assert np.abs(d[burst]).max() <= 3e-3 and np.abs(d[burst]).max() > 2.5e-3
    assert not d[:101].any() and not d[onset_cycle(0.15, DT):].any()
    out2, _ = fault("noise", size=3e-3, duration_s=0.05, seed=4).series(r, DT)
    assert np.array_equal(out, out2)


def test_intermittent_windows():
    r, t = healthy()
    out, _ = fault("intermittent", size=4e-3, period_s=0.05, on_s=0.01).series(r, DT)
    d = out - r
    for k in range(101, N):
        ph = math.fmod(t[k] - 0.1, 0.05)
        assert d[k] == pytest.approx(4e-3 if ph < 0.01 else 0.0, abs=1e-15), k


def test_duration_ends_the_fault():
    r, _ = healthy()
    out, _ = fault("bias", size=1e-3, duration_s=0.1).series(r, DT)
    assert np.all(out[101:201] != r[101:201]) and np.array_equal(out[201:], r[201:])


def test_bad_fault_arguments():
    with pytest.raises(ValueError):
        Fault(joint=7, sensor="encoder", kind="bias", onset_s=0.1)     # more than any arm (1..6); a scenario
    with pytest.raises(ValueError):                                       # checks the joint against its robot's NJ
        Fault(joint=0, sensor="encoder", kind="bias", onset_s=0.1)
    with pytest.raises(ValueError):
        Fault(joint=1, sensor="gyro", kind="bias", onset_s=0.1)
    with pytest.raises(ValueError):
        Fault(joint=1, sensor="encoder", kind="melt", onset_s=0.1)
