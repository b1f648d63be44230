"""thmb host harness: the simulated arm (the PUMA-3 of the paper by default, or any robot of robots/<name>/),
computed-torque control, fault injection, scenarios, campaigns, plots, and the transports (in-process C monitor,
CAN) that drive the monitor."""

__version__ = "0.1.0"

#: The robot of the paper's set-up: the core, harness, bus and scenarios default to it (docs/robots.md).
DEFAULT_ROBOT = "puma560"
#: Most joints a monitored chain may have (the C core's THMB_NJ <= 6).
MAX_JOINTS = 6
