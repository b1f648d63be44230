"""The computed-torque controller the paper assumes (eq. 1), evaluated with the ESTIMATED model.

    v   = qdd_d + Kd (qd_d - qd_c) + Kp (q_d - q_c)
    tau = M^(q_c) v + N^(q_c, qd_c)  =  RNEA_est(q_c, qd_c, v)

``q_c, qd_c`` are what the controller sees: the measured encoder and tachometer values (float32, as sent), or,
with ``substitution``, the monitor's validated (possibly substituted) values. A joint whose sample is invalid holds
its last valid value. ``tau`` is held (zero-order hold) for the whole step.

The estimated model (any robot: plant.models(robot=...)) is, for the PUMA 560 joints 1-3, the 9-parameter AKB
model with p_est = P_AKB: Pinocchio built by ``puma.pinocchio_model(drop_products=True)`` (base parameters exactly P_AKB, products of inertia dropped, Ia3 as
armature). Pinocchio's RNEA gives M^ v + N^ in one call (about 1 us from Python, 0.2 us in C++), faster than
the C Model's three calls (trig, inertia, bias) and in double precision; the monitor evaluates the same model in
float32 (the difference, < 1e-6 relative, is covered by its rounding term). The C++ speed path
(_simcore.cpp, thmbsim_control) runs the same law; test_sim_plant.py checks both agree.
"""
from __future__ import annotations

import numpy as np

class ComputedTorque:
    """Reference (pure Python) computed-torque law over a Pinocchio estimated model."""

    def __init__(self, est_model, kp, kd):
        import pinocchio as pin

        self._pin = pin
        self.model = est_model
        self.data = est_model.createData()
        nj = self.nj = int(est_model.nq)       # the joint count of the estimated model (any serial arm, 1..6)
        self.kp = np.broadcast_to(np.asarray(kp, dtype=float), (nj,)).copy()
        self.kd = np.broadcast_to(np.asarray(kd, dtype=float), (nj,)).copy()
        if np.any(self.kp <= 0) or np.any(self.kd <= 0):
            raise ValueError("controller gains must be > 0")
        self.q_hold = np.zeros(nj)
        self.qd_hold = np.zeros(nj)

    def reset(self, q0, qd0) -> None:
        self.q_hold[:] = q0
        self.qd_hold[:] = qd0

    def command(self, q_d, qd_d, qdd_d, q_c, qd_c, q_ok=None, qd_ok=None):
        """(tau, v) for the sensed state; invalid joints (ok false) hold their last valid value."""
        q_c = np.asarray(q_c, dtype=float)
        qd_c = np.asarray(qd_c, dtype=float)
        if q_ok is None:
            self.q_hold[:] = q_c
        else:
            self.q_hold[q_ok] = q_c[q_ok]
        if qd_ok is None:
            self.qd_hold[:] = qd_c
        else:
            self.qd_hold[qd_ok] = qd_c[qd_ok]
        v = qdd_d + self.kd * (qd_d - self.qd_hold) + self.kp * (q_d - self.q_hold)
        tau = self._pin.rnea(self.model, self.data, self.q_hold, self.qd_hold, v).copy()
        return tau, v
