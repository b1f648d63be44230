"""thmb-harness campaign [options]"""
from __future__ import annotations

import sys

from ..campaign import TARGETS
from ..cli import UsageError
from ..scenario import MODES
from ._common import add_min_checked


def add_subparser(sub):
    p = sub.add_parser("campaign", help="Monte Carlo / vertex sweep, summary table per monitor mode",
                       description="Sweep parameter draws x trajectories x gains (fault-free runs) and faults x fault "
                       "times (fault runs), each run fed to every monitor mode side by side, on all cores or a Dask "
                       "cluster; then bisect the minimum detectable bias and drift per sensor and joint. Finished "
                       "runs go to --out/chunks/*.parquet as they finish (with the configuration and seed), so a "
                       "killed campaign is finished by --resume DIR. Prints the summary table (counts with exact "
                       "95 %% confidence bounds) and writes summary.json, summary.txt, runs.csv and the summary "
                       "plots to --out. Deterministic for a --seed, on either back end. Exit 1 when a run failed "
                       "(an error, or its monitor checked less than --min-checked of its samples).")
    p.add_argument("--out", default="out/campaign", help="output directory (default: out/campaign)")
    p.add_argument("--resume", metavar="DIR", help="finish the campaign stored in DIR (its configuration is taken "
                   "from DIR/campaign.json; the sweep options are ignored, the back-end options apply)")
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
    p.add_argument("--joints", default="all", help="joints to fault: a comma list or all (default all: 1..NJ of the "
                   "robot)")
    p.add_argument("--robot", default=None, help="the robot (robots/<name>/; default: the base scenario's, else "
                   "puma560)")
    p.add_argument("--fault-times", default="0.3,0.55", help="fault onset times [s] (default 0.3,0.55)")
    p.add_argument("--fault-draws", type=int, default=1, help="random parameter draws per fault run (default 1)")
    p.add_argument("--no-substitution", action="store_true",
                   help="fault runs without substitution (the controller keeps using the faulty sensor)")
    p.add_argument("--modes", default=",".join(MODES), help="monitor modes (default box,paper-l2,fixed)")
    p.add_argument("--no-mdd", action="store_true", help="skip the minimum-detectable-size bisection")
    p.add_argument("--mdd-times", default="0.3,0.55", help="fault times of the bisection runs (default 0.3,0.55)")
    p.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    add_min_checked(p)
    p.add_argument("--target-sample-rate", type=float, default=TARGETS["per_sample"], metavar="P",
                   help="state the fault-free samples needed to show a false-alarm rate < P per checked sample "
                   f"(default {TARGETS['per_sample']:g})")
    p.add_argument("--target-run-rate", type=float, default=TARGETS["per_run"], metavar="P",
                   help=f"... and the fault-free runs needed for < P per run (default {TARGETS['per_run']:g})")
    p.add_argument("--backend", choices=("local", "dask"), default="local",
                   help="local: a process pool on this machine (default); dask: a Dask distributed cluster")
    p.add_argument("--scheduler", metavar="ADDRESS", help="--backend dask: an existing scheduler (tcp://host:8786)")
    p.add_argument("--workers", type=int, default=None,
                   help="--backend dask without --scheduler: a LocalCluster of N worker processes (default: all "
                   "cores); --backend local: the same as --jobs")
    p.add_argument("--jobs", type=int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--chunk-runs", type=int, default=None, metavar="N",
                   help="write a result chunk every N finished tasks (default: tasks/50, within 10..1000)")
    p.add_argument("--chunk-seconds", type=float, default=5.0, metavar="S",
                   help="... or every S seconds, whichever comes first (default 5)")
    p.add_argument("--no-plots", action="store_true", help="skip the summary plots")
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
    from ..backends import make_backend
    from ..campaign import Campaign, CampaignIncomplete, table
    from ..campaign_store import Store, StoreError

    if args.scheduler and args.backend != "dask":
        raise UsageError("--scheduler: only with --backend dask")
    if args.workers is not None and args.workers < 1 or args.jobs is not None and args.jobs < 1:
        raise UsageError("--workers/--jobs: must be >= 1")
    if args.chunk_runs is not None and args.chunk_runs < 1 or args.chunk_seconds <= 0:
        raise UsageError("--chunk-runs/--chunk-seconds: must be > 0")
    for t in (args.target_sample_rate, args.target_run_rate):
        if not 0.0 < t < 1.0:
            raise UsageError(f"--target-*-rate: must be in (0, 1) (got {t:g})")
    if args.resume:
        out = args.resume
        st = Store(out)
        try:
            cfg = st.open()
        except StoreError as e:
            raise UsageError(str(e)) from None
        c = Campaign.from_dict(cfg["campaign"], jobs=args.jobs or (args.workers if args.backend == "local" else None))
    else:
        out = args.out
        c = _from_args(args)
        st = Store(out)
        if st.exists():
            try:
                prev = st.open()
                n_stored = st.index().count
            except StoreError as e:
                raise UsageError(f"{e} (remove {out} or choose another --out)") from None
            if n_stored < prev.get("tasks", 0):
                raise UsageError(f"{out} holds an unfinished campaign ({n_stored} of {prev.get('tasks')} tasks): "
                                 f"finish it with --resume {out}, or remove it / choose another --out")
    backend = make_backend(args.backend, args.workers if args.backend == "dask" else (args.jobs or args.workers),
                           args.scheduler)
    try:
        if hasattr(backend, "start"):
            backend.start()
        try:
            res = c.run(out_dir=out, progress=not args.no_progress, backend=backend, resume=bool(args.resume),
                        chunk_runs=args.chunk_runs, chunk_s=args.chunk_seconds, plots=not args.no_plots)
        except StoreError as e:
            raise UsageError(str(e)) from None
        except CampaignIncomplete as e:
            sys.stderr.write(f"thmb-harness: campaign incomplete: {e}\n")
            return 1
    finally:
        if hasattr(backend, "close"):
            backend.close()
    m, info = res["meta"], res["info"]
    modes = res["summary"]["modes"]
    where = (f"dask {info.get('scheduler')}, {info.get('workers')} workers" if info["backend"] == "dask" else
             f"local pool, {info.get('workers')} processes")
    print(f"campaign: {m['jobs']} runs x {len(modes)} modes + {m['tasks'] - m['jobs']} bisections, "
          f"{m['cycles_simulated']} cycles, {info['wall_s']:.1f} s wall ({where}), seed {c.seed}"
          + (f"; resumed: {info['resumed_from']} tasks were stored, {info['ran']} run now" if args.resume else ""))
    print(table(res["summary"]))
    print(f"wrote {out}/summary.json, summary.txt, runs.csv, chunks/*.parquet"
          + "".join(f", {p}" for p in info.get("plots", [])))
    for mode, pm in res["summary"]["per_mode"].items():
        if pm["runs_with_unexpected_unchecked"]:
            sys.stderr.write(f"thmb-harness: warning: {mode}: {pm['samples_unchecked_unexpected']} samples in "
                             f"{pm['runs_with_unexpected_unchecked']} runs unchecked for another reason than an "
                             "isolation (runs.csv: checked_share)\n")
    errs = list(res["summary"]["errors"])
    for mode, pm in res["summary"]["per_mode"].items():
        if pm["runs_checked_too_little"]:
            errs.append(f"{pm['runs_checked_too_little']} {mode} runs checked less than --min-checked "
                        f"{c.min_checked:g} of their samples (failed runs): {', '.join(pm['failed_runs'][:5])}")
    for e in errs[:8]:
        sys.stderr.write(f"thmb-harness: run failed: {e}\n")
    return 1 if errs else 0


def _from_args(args):
    from ..campaign import Campaign
    from ..faults import KINDS, SENSORS

    if args.duration <= 0:
        raise UsageError("--duration: must be > 0")
    if args.random < 0 or args.fault_draws < 0:
        raise UsageError("--random/--fault-draws: must be >= 0")
    robot = args.robot or _base_robot(args.base)
    nj, npar = _sizes(robot)
    if args.vertices == "all":
        if npar > 16:
            raise UsageError(f"--vertices all: robot {robot} has 2^{npar} vertices; give N or a list")
        verts = tuple(range(2 ** npar))
    elif "," in args.vertices:
        verts = _list(args.vertices, int, "vertices")
    else:
        try:
            verts = tuple(range(int(args.vertices)))
        except ValueError:
            raise UsageError(f"--vertices: expected all, N or a list (got {args.vertices!r})") from None
    if any(not 0 <= v < 2 ** npar for v in verts):
        raise UsageError(f"--vertices: indices must be in 0..{2 ** npar - 1} (robot {robot}: {npar} base parameters)")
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
    joints = tuple(range(1, nj + 1)) if args.joints == "all" else _list(args.joints, int, "joints")
    if any(not 1 <= j <= nj for j in joints):
        raise UsageError(f"--joints: must be among 1..{nj} (robot {robot})")
    modes = _list(args.modes, str, "modes")
    if any(m not in MODES for m in modes):
        raise UsageError(f"--modes: must be among {', '.join(MODES)}")
    try:
        trajs = tuple(_traj(x) for x in args.trajectories.split(",") if x)
    except ValueError:
        raise UsageError(f"--trajectories: unknown or bad entry in {args.trajectories!r}") from None
    return Campaign(base=args.base, robot=args.robot, duration_s=args.duration, trajectories=trajs, gains=tuple(gains), vertices=verts,
                    random_draws=args.random, fault_kinds=kinds, fault_sensors=sensors, fault_joints=joints,
                    fault_times=_list(args.fault_times, float, "fault-times"), fault_draws=args.fault_draws,
                    fault_substitution=not args.no_substitution,
                    modes=modes, mdd=not args.no_mdd, mdd_times=_list(args.mdd_times, float, "mdd-times"),
                    seed=args.seed, jobs=args.jobs or args.workers, min_checked=args.min_checked,
                    targets={"per_sample": args.target_sample_rate, "per_run": args.target_run_rate})


def _base_robot(path) -> str:
    """The robot of the base scenario (its top-level robot key), default puma560."""
    if not path:
        return "puma560"
    from ..scenario import load_scenario

    return load_scenario(path).robot


def _sizes(robot: str) -> tuple[int, int]:
    from ..scenario import robot_sizes

    return robot_sizes(robot)
