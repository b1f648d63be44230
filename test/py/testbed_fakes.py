"""Test doubles for the test-bed tests (not a test module): a pure-Python fixed-threshold monitor behind the
Transport interface, so the runner, report and CLI plumbing are tested independently of the C monitor."""
from __future__ import annotations

import numpy as np

from thmb_host.transport import MonitorInput, MonitorOutput, Transport

NJ = 3


class FixedTransport(Transport):
    """|q_des - q_enc| <= fixed_pos and |qd_des - qd_tach| <= fixed_vel, first exceedance isolates that sensor
    (latched); invalid samples are not checked. Mirrors the FIXED mode's contract in a few lines."""

    name = "python-fixed"

    def start(self, monitor_config: dict) -> None:
        self.pos = np.asarray(monitor_config["fixed_pos"], dtype=float)
        self.vel = np.asarray(monitor_config["fixed_vel"], dtype=float)
        self.nj = len(self.pos)                       # the robot's joint count (3 for the PUMA)
        self.iso = np.zeros(self.nj, dtype=np.uint8)
        self.started = True
        self.steps = 0

    def step(self, inp: MonitorInput) -> MonitorOutput:
        self.steps += 1
        z = lambda dt=np.float32: np.zeros(self.nj, dtype=dt)  # noqa: E731
        e = (np.asarray(inp.q_des) - np.asarray(inp.q_enc)).astype(np.float32)
        ed = (np.asarray(inp.qd_des) - np.asarray(inp.qd_tach)).astype(np.float32)
        ok_e = np.asarray(inp.enc_valid, dtype=bool) & (self.iso != 2)
        ok_t = np.asarray(inp.tach_valid, dtype=bool) & (self.iso != 3)
        ex_e = ok_e & (np.abs(e) > self.pos)
        ex_t = ok_t & (np.abs(ed) > self.vel)
        self.iso[(self.iso == 0) & ex_e] = 2
        self.iso[(self.iso == 0) & ex_t] = 3
        flags = 0x1 if (ex_e.any() or ex_t.any()) else 0
        return MonitorOutput(
            cycle=inp.cycle, status=0, flags=flags,
            enc_residual=e, enc_lo=(-self.pos).astype(np.float32), enc_hi=self.pos.astype(np.float32),
            enc_ratio=(np.abs(e) / self.pos).astype(np.float32), enc_tests=(ex_e * 8).astype(np.uint8),
            enc_sample=z(np.uint8), enc_checked=ok_e, enc_fault=self.iso == 2,
            tach_residual=ed, tach_lo=(-self.vel).astype(np.float32), tach_hi=self.vel.astype(np.float32),
            tach_ratio=(np.abs(ed) / self.vel).astype(np.float32), tach_tests=(ex_t * 8).astype(np.uint8),
            tach_sample=z(np.uint8), tach_checked=ok_t, tach_fault=self.iso == 3,
            q_valid=np.asarray(inp.q_enc, dtype=np.float32), qd_valid=np.asarray(inp.qd_tach, dtype=np.float32),
            q_unc=z(), qd_unc=z(), u=z(), f_bound=z(), jerk=z(), isolation=self.iso.copy(), lost=z(bool))
