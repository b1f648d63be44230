"""thmb host harness: simulated PUMA 560 joints 1-3, computed-torque control, fault injection,
scenarios, campaigns, plots, and the transports (in-process C monitor, CAN) that drive the monitor."""

__version__ = "0.1.0"
