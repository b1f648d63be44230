"""thmb-harness campaign [options]"""
from __future__ import annotations

import sys

from ..cli import UsageError
from ..scenario import MODES


def add_subparser(sub):
    p = sub.add_parser("campaign", help="Monte Carlo / vertex sweep, summary table per monitor mode",
                       description="Sweep parameter draws x trajectories x gains (fault-free runs) and faults x fault "
                       "times (fault runs), each run fed to every monitor mode side by side, on all cores; then "
                       "bisect the minimum detectable bias and drift per sensor and joint. Prints the summary table "
                       "and writes summary.json, summary.txt and runs.csv to --out. Deterministic for a --seed.")
    p.add_argument("--out", default="out/campaign", help="output directory (default: out/campaign)")
    p.add_argument("--base", help="base scenario (default: built-in defaults = paper set-up)")
    p.add_argument("--duration", type=float, default=1.0, help="seconds per run (default 1.0)")
    p.add_argument("--trajectories", default="paper,multisine,minjerk",
                   help="comma list of paper, multisine, minjerk; NAME@T0 starts at T0 s (default: all three)")
    p.add_argument("--gains", default="400:40,400:10", help="comma list of KP:KD (default 400:40,400:10)")
    p.add_argument("--vertices", default="0",
                   help="box vertices: 'all' (512), a count N (the first N), or a list 0,511,... (default 0)")
    p.add_argument("--random", type=int, default=20, help="random interior parameter draws (default 20)")
    p.add_argument("--faults", default="stuck,zero,bias,gain,drift,noise,intermittent",
                   help="fault kinds for the fault runs ('none' for none)")
    p.add_argument("--sensors", default="encoder,tacho", help="sensors to fault (default both)")
    p.add_argument("--joints", default="1,2,3", help="joints to fault (default 1,2,3)")
    p.add_argument("--fault-times", default="0.3,0.55", help="fault onset times [s] (default 0.3,0.55)")
    p.add_argument("--fault-draws", type=int, default=1, help="random parameter draws per fault run (default 1)")
    p.add_argument("--no-substitution", action="store_true",
                   help="fault runs without substitution (the controller keeps using the faulty sensor)")
    p.add_argument("--modes", default=",".join(MODES), help="monitor modes (default box,paper-l2,fixed)")
    p.add_argument("--no-mdd", action="store_true", help="skip the minimum-detectable-size bisection")
    p.add_argument("--mdd-times", default="0.3,0.55", help="fault times of the bisection runs (default 0.3,0.55)")
    p.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_campaign)


def _list(s, conv, what):
    try:
        return tuple(conv(x) for x in s.split(",") if x.strip())
    except ValueError:
        raise UsageError(f"--{what}: cannot parse {s!r}") from None


def _traj(x):
    name, _, t0 = x.partition("@")
    from ..campaign import TRAJECTORIES

    if name not in TRAJECTORIES:
        raise ValueError(name)
    return (name, float(t0)) if t0 else name


def _campaign(args) -> int:
    from ..campaign import Campaign, table
    from ..faults import KINDS, SENSORS

    if args.duration <= 0:
        raise UsageError("--duration: must be > 0")
    if args.random < 0 or args.fault_draws < 0:
        raise UsageError("--random/--fault-draws: must be >= 0")
    if args.vertices == "all":
        verts = tuple(range(512))
    elif "," in args.vertices:
        verts = _list(args.vertices, int, "vertices")
    else:
        try:
            verts = tuple(range(int(args.vertices)))
        except ValueError:
            raise UsageError(f"--vertices: expected all, N or a list (got {args.vertices!r})") from None
    if any(not 0 <= v < 512 for v in verts):
        raise UsageError("--vertices: indices must be in 0..511")
    gains = []
    for g in args.gains.split(","):
        try:
            kp, kd = (float(x) for x in g.split(":"))
        except ValueError:
            raise UsageError(f"--gains: expected KP:KD (got {g!r})") from None
        if kp <= 0 or kd <= 0:
            raise UsageError(f"--gains: must be > 0 (got {g!r})")
        gains.append((kp, kd))
    kinds = () if args.faults == "none" else _list(args.faults, str, "faults")
    for k in kinds:
        if k not in KINDS:
            raise UsageError(f"--faults: unknown kind {k!r} (known: {', '.join(KINDS)})")
    sensors = _list(args.sensors, str, "sensors")
    if any(x not in SENSORS for x in sensors):
        raise UsageError(f"--sensors: must be among {', '.join(SENSORS)}")
    joints = _list(args.joints, int, "joints")
    if any(j not in (1, 2, 3) for j in joints):
        raise UsageError("--joints: must be among 1,2,3")
    modes = _list(args.modes, str, "modes")
    if any(m not in MODES for m in modes):
        raise UsageError(f"--modes: must be among {', '.join(MODES)}")
    try:
        trajs = tuple(_traj(x) for x in args.trajectories.split(",") if x)
    except ValueError:
        raise UsageError(f"--trajectories: unknown or bad entry in {args.trajectories!r}") from None
    c = Campaign(base=args.base, duration_s=args.duration, trajectories=trajs, gains=tuple(gains), vertices=verts,
                 random_draws=args.random, fault_kinds=kinds, fault_sensors=sensors, fault_joints=joints,
                 fault_times=_list(args.fault_times, float, "fault-times"), fault_draws=args.fault_draws,
                 fault_substitution=not args.no_substitution,
                 modes=modes, mdd=not args.no_mdd, mdd_times=_list(args.mdd_times, float, "mdd-times"),
                 seed=args.seed, jobs=args.jobs)
    res = c.run(out_dir=args.out, progress=not args.no_progress)
    m = res["meta"]
    print(f"campaign: {m['jobs']} runs x {len(modes)} modes, {m['cycles_simulated']} cycles, "
          f"{m['wall_s']:.1f} s wall, seed {args.seed}")
    print(table(res["summary"]))
    print(f"wrote {args.out}/summary.json, summary.txt, runs.csv")
    errs = res["summary"]["errors"]
    for e in errs[:5]:
        sys.stderr.write(f"thmb-harness: run failed: {e}\n")
    return 1 if errs else 0
