"""Healthy joint sensors: a quantising encoder and a tachometer with bounded, seeded noise.

* Encoder: ``q_enc = res * round(q / res)`` (mid-tread, round half to even), so ``|q_enc - q| <= res/2``;
  ``res = 0`` is an ideal encoder.
* Tachometer: ``qd_tach = qd + n``, ``n ~ uniform(-bound, bound)`` drawn once per run from
  ``numpy.random.default_rng(seed)``, so ``|qd_tach - qd| <= bound`` and a run is reproducible.

Both are sampled once per control step at t_k = k*dt and handed to the monitor as float32 (as a joint controller
would send them). The C++ speed path (_simcore.cpp, ``thmbsim_sense``) implements the same arithmetic;
test/py/test_sim_plant.py checks that both agree.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NJ = 3          # the default robot's joint count (a scalar resolution / bound with no ``nj``)


@dataclass
class Encoder:
    """Quantising position sensor, resolution ``res`` [rad] per joint (0 = exact)."""

    res: np.ndarray
    nj: int | None = None

    def __post_init__(self):
        a = np.asarray(self.res, dtype=float)
        self.nj = self.nj or (a.size if a.ndim else NJ)
        self.res = np.broadcast_to(a, (self.nj,)).copy()
        if np.any(self.res < 0) or not np.all(np.isfinite(self.res)):
            raise ValueError("encoder resolution must be finite and >= 0")

    def read(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        r = np.where(self.res > 0, self.res, 1.0)
        return np.where(self.res > 0, r * np.round(q / r), q)

    @property
    def error_bound(self) -> np.ndarray:
        """Bound on |q_enc - q| [rad] (res/2)."""
        return self.res / 2.0


@dataclass
class Tachometer:
    """Velocity sensor with noise uniform in +-``bound`` [rad/s] per joint, seeded."""

    bound: np.ndarray
    seed: int = 0
    nj: int | None = None

    def __post_init__(self):
        a = np.asarray(self.bound, dtype=float)
        self.nj = self.nj or (a.size if a.ndim else NJ)
        self.bound = np.broadcast_to(a, (self.nj,)).copy()
        if np.any(self.bound < 0) or not np.all(np.isfinite(self.bound)):
            raise ValueError("tachometer noise bound must be finite and >= 0")

    def noise(self, n: int) -> np.ndarray:
        """The noise of samples 0..n-1, shape (n, nj), |noise| <= bound (exactly reproducible for a seed)."""
        rng = np.random.default_rng(self.seed)
        u = rng.uniform(-1.0, 1.0, size=(n, self.nj))
        return u * self.bound

    def read(self, qd, noise_row) -> np.ndarray:
        return np.asarray(qd, dtype=float) + noise_row

    @property
    def error_bound(self) -> np.ndarray:
        return self.bound.copy()
