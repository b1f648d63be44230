"""Trajectories: analytic derivatives, the paper's sine, minimum-jerk boundary conditions, integer-step time."""
import numpy as np
import pytest

from thmb_host import trajectory as tr


@pytest.mark.parametrize("traj", [tr.PAPER_SINE, tr.MULTISINE, tr.MINJERK, tr.Shifted(tr.PAPER_SINE, 0.37)],
                         ids=["sine", "multisine", "minjerk", "shifted"])
def test_derivatives_are_consistent(traj):
    t = np.linspace(0.013, 1.9, 400)
    h = 1e-6
    for order in range(3):
        num = (traj.derivs(t + h, order) - traj.derivs(t - h, order)) / (2 * h)
        ana = traj.derivs(t, order + 1)
        assert np.allclose(num, ana, rtol=1e-5, atol=1e-5), order


def test_paper_sine_values():
    q, qd, qdd = tr.PAPER_SINE.sample([0.0, 1.3])
    assert np.allclose(q[0], [0.0, 0.3, -0.5])
    assert np.allclose(qd[0], [0.8 * 1.5, 0.5 * 2.0, 0.6 * 2.5])
    # threshold-rigor.md section 6: qd1(1.3 s) = 0.8 * 1.5 * cos(1.95) = -0.444 rad/s
    assert qd[1, 0] == pytest.approx(-0.4442, abs=1e-4)
    assert np.allclose(qdd[1], -np.array([0.8, 0.5, 0.6]) * np.array([1.5, 2.0, 2.5]) ** 2
                       * np.sin(np.array([1.5, 2.0, 2.5]) * 1.3))


def test_minjerk_rests_at_waypoints():
    m = tr.MINJERK
    ends = np.concatenate([[0.0], np.cumsum(m.durations + m.dwell)])
    for i, wp in enumerate(m.waypoints):
        q, qd, qdd = m.sample([ends[i]])
        assert np.allclose(q[0], wp, atol=1e-12)
        assert np.allclose(qd[0], 0, atol=1e-12) and np.allclose(qdd[0], 0, atol=1e-12)
    q, qd, qdd = m.sample([ends[-1] + 5.0])
    assert np.allclose(q[0], m.waypoints[-1]) and not qd.any() and not qdd.any()


def test_time_grid_is_integer_steps():
    g = tr.PAPER_SINE.grid(2001, 1e-3)
    assert g[1300] == 1300 * 1e-3 and g[2000] == 2.0


def test_bad_arguments():
    with pytest.raises(ValueError):
        tr.Sine([0, 0], [1, 1, 1], [1, 1, 1])
    with pytest.raises(ValueError):
        tr.MinJerk([[0, 0, 0], [1, 1, 1]], [0.0])
    with pytest.raises(ValueError):
        tr.MultiSine([0, 0, 0], [[1, 1, 1]], [[1, 1, 1], [2, 2, 2]])
