"""The test bed's view of a robot: what the plant, the controller, the sensors, the scenarios and the campaign take
from ``robots/<name>/`` (docs/robots.md, robot-build conventions).

    >>> from thmb_host.arm import arm
    >>> a = arm("ur5")
    >>> a.nj, a.np
    (6, 36)

* sizes, joint and base-parameter names, the nominal base parameters (``gen/robot.json``, as the generated C core
  has them);
* the default limits, sensors and uncertainty of the description: ``box`` is the default half-width of the
  parameter box per base parameter, ``max(dp, dp_rel |p_nom|)`` (robot.toml's absolute floor and relative share;
  the monitor's default ``dp`` and the box the plant's parameter errors are drawn from);
* the Pinocchio models of the plant and of the controller's estimate (:meth:`Arm.models`);
* the named trajectories of the arm (trajectory.named: the paper's for the PUMA-3, the same families scaled to the
  joint limits for any other arm).

The default robot is ``puma560`` (the paper's set-up). A robot is named by the scenario's top-level ``robot`` key
or the command line's ``--robot``.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from . import DEFAULT_ROBOT, MAX_JOINTS
from . import trajectory as tr
from .robot import ROBOTS_DIR, RobotError, load_robot



def shipped() -> list[str]:
    """The robots with a description under robots/."""
    return sorted(p.parent.name for p in ROBOTS_DIR.glob("*/robot.toml"))


@dataclass(frozen=True, eq=False)
class Arm:
    """One robot as the test bed uses it (build with :func:`arm`, cached)."""

    name: str
    nj: int
    np: int
    joint_names: tuple
    param_names: tuple
    param_units: tuple
    p_nom: np.ndarray          # nominal base parameters (double, robot.json)
    p_nom_f32: np.ndarray      # as the C core has them (float)
    dp: np.ndarray             # robot.toml's absolute half-widths (0 where only dp_rel is given)
    dp_rel: np.ndarray         # its relative half-widths (0 where only dp is given)
    limits: dict               # q_limit, qd_limit, qdd_limit: (nj,) arrays
    sensors: dict              # enc_res_rad, tach_noise: (nj,) arrays
    gravity: np.ndarray        # gravity in the base (DH) or URDF root frame [m/s^2]
    robot: object              # thmb_host.robot.Robot (the validated description)
    gen: dict                  # robot.json

    @property
    def box(self) -> np.ndarray:
        """Default half-widths of the parameter box: max(dp, dp_rel |p_nom|) per base parameter."""
        return np.maximum(self.dp, self.dp_rel * np.abs(self.p_nom))

    @property
    def folder(self) -> Path:
        return ROBOTS_DIR / self.name

    @property
    def scenario_dir(self) -> Path:
        """Where the robot's own scenarios live (robots/<name>/scenarios/)."""
        return self.folder / "scenarios"

    @property
    def gravity_z(self) -> float | None:
        """Gravity as the number a scenario's ``plant.gravity`` writes when it is along the base z axis, else None."""
        g = self.gravity
        return float(g[2]) if g[0] == 0.0 and g[1] == 0.0 else None

    def trajectories(self) -> dict:
        """{name: trajectory.Trajectory}: the arm's named trajectories."""
        return tr.named(self.name, self.limits)

    def models(self, delta=None, drop_dropped: bool = False, gravity=None, payload=None):
        """(plant, estimate) Pinocchio models: the plant with base-parameter error ``delta`` (None: zero), every
        full parameter of the description (those the model drops too, unless drop_dropped: then the model error is
        delta only), and an optional payload ``(mass [kg], point [m])``: a point mass rigidly attached to the last
        monitored link at that point of its frame (the frame of the monitor's payload_point), added to the plant
        only; the estimate = the model the monitor and the controller assume (p_est = p_nom: the dropped parameters
        zero, no payload). gravity: a number (along the base z axis) or a 3-vector, default the description's."""
        import pinocchio as pin

        plant, _ = self.robot.pinocchio_model(delta=delta, drop_dropped=drop_dropped, gen=self.gen)
        est, _ = self.robot.pinocchio_model(delta=None, drop_dropped=True, gen=self.gen)
        if payload is not None:
            m, point = float(payload[0]), np.asarray(payload[1], dtype=float).reshape(3)
            if not (m >= 0.0 and np.all(np.isfinite(point))):
                raise ValueError(f"payload: mass >= 0 and a finite point needed (got {payload!r})")
            plant.inertias[self.nj] = plant.inertias[self.nj] + pin.Inertia(m, point, np.zeros((3, 3)))
        if gravity is not None:
            g = np.asarray(gravity, dtype=float)
            g = np.array([0.0, 0.0, float(g)]) if g.ndim == 0 else g.reshape(3)
            plant.gravity.linear = g
            est.gravity.linear = g
        return plant, est


@lru_cache(maxsize=None)
def arm(name: str | None = None) -> Arm:
    """The (cached) test-bed view of robot ``name`` (default puma560); RobotError when robots/<name> is missing."""
    name = name or DEFAULT_ROBOT
    if not (ROBOTS_DIR / name / "robot.toml").exists():
        raise RobotError(f"robot {name!r}: no robots/{name}/robot.toml (robots here: {', '.join(shipped())})")
    r = load_robot(name)
    g = r.generated()
    nj, npar = int(g["nj"]), int(g["np"])
    u = g["uncertainty"]
    z = np.zeros(npar)

    def per_joint(d, k):
        return np.array(d[k], dtype=float).reshape(nj)

    return Arm(name=name, nj=nj, np=npar, joint_names=tuple(g["joint_names"]), param_names=tuple(g["param_names"]),
               param_units=tuple(g["param_units"]), p_nom=np.array(g["p_nom"], dtype=float),
               p_nom_f32=np.array(g["p_nom_f32"], dtype=np.float32),
               dp=np.array(u.get("dp", z), dtype=float), dp_rel=np.array(u.get("dp_rel", z), dtype=float),
               limits={k: per_joint(g["limits"], k) for k in ("q_limit", "qd_limit", "qdd_limit")},
               sensors={k: per_joint(g["sensors"], k) for k in ("enc_res_rad", "tach_noise")},
               gravity=np.array([float(x) for x in g["gravity_root"]]), robot=r, gen=g)
