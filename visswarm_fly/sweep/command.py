"""`visswarm-fly sweep SWEEP [--engine local|dask|ray] [--address ADDR] [--workers N] [--out DIR]`.

SWEEP is a sweep file (`spec`), or the name of one shipped in mission/sweeps/ (e.g.
`range-limit`). Every run writes `DIR/run-<hash>/` (a run directory of `sim`, no plots
unless `--plots`, plus settings.json); DIR/sweep.csv and DIR/sweep.png are written at the
end. DIR (default runs/sweep-<name>) may hold an earlier attempt: its finished runs are
not run again (resume). One line per finished run, one summary line; exit 0, 1 when a run
failed (its error is in sweep.csv), 130 after Ctrl-C (run the same command to resume).
`--seeds N` and `--duration S` shrink a study (N seeds of the same root, sim.duration S).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from visswarm_fly.arguments import number, whole
from visswarm_fly.errors import InputError

MAX_WORKERS = 1024
MAX_DURATION_S = 1e6


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from visswarm_fly.sweep.engines import ENGINES

    parser.add_argument(
        "sweep", metavar="SWEEP",
        help="a sweep file (YAML), or the name of a bundled one (e.g. range-limit)",
    )
    parser.add_argument(
        "--engine", choices=ENGINES, default="local",
        help="local processes (default), or a Dask cluster (the [dask] extra); ray: not supported",
    )
    parser.add_argument(
        "--address", default=None, metavar="ADDR",
        help="the Dask scheduler, e.g. tcp://HOST:8786 (default $DASK_SCHEDULER_ADDRESS, "
        "else a local cluster of --workers processes)",
    )
    parser.add_argument(
        "--workers", type=whole(1, MAX_WORKERS), default=None, metavar="N",
        help="worker processes on this machine (default: its cores)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR",
        help="the sweep directory (default runs/sweep-<name>); an earlier attempt there resumes",
    )
    parser.add_argument(
        "--seeds", type=whole(1, 10_000), default=None, metavar="N",
        help="N seeds instead of the file's seeds.count (same root)",
    )
    parser.add_argument(
        "--duration", type=number(None, MAX_DURATION_S, above=0.0, unit=" s"), default=None,
        metavar="S", help="simulated seconds of every run (sets sim.duration)",
    )
    parser.add_argument("--plots", action="store_true", help="draw each run's plots too")
    parser.add_argument(
        "--plan", action="store_true", help="check the sweep file and list its runs; run nothing"
    )


def sweep_file(argument: str) -> Path:
    """The sweep file: the path itself, else mission/sweeps/<name>.yaml shipped with us."""
    from visswarm_fly.mission.bundled import bundled_dir

    path = Path(argument)
    if path.exists() or len(path.parts) != 1:
        if not path.is_file():
            raise InputError(f"{path}: sweep: no such file")
        return path
    folder = bundled_dir()
    found = folder / "sweeps" / f"{argument.removesuffix('.yaml')}.yaml" if folder else None
    if found is None or not found.is_file():
        shipped = sorted(p.stem for p in (folder / "sweeps").glob("*.yaml")) if folder else []
        raise InputError(
            f"{argument}: sweep: no such file or bundled sweep "
            f"(bundled: {', '.join(shipped) or 'none found'})"
        )
    return found


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from visswarm_fly.sweep.engines import check_engine, default_workers, run_tasks
    from visswarm_fly.sweep.plan import check_plan, plan_runs, read_base
    from visswarm_fly.sweep.results import plot_png, write_csv
    from visswarm_fly.sweep.spec import load_sweep
    from visswarm_fly.sweep.worker import Result, Task, is_finished

    check_engine(args.engine, args.address)
    spec = load_sweep(sweep_file(args.sweep), seed_count=args.seeds)
    if args.duration is not None:
        if "sim.duration" in spec.keys:
            raise InputError("--duration: the sweep varies sim.duration")
        fixed = tuple(p for p in spec.fixed if p[0] != "sim.duration")
        spec = dataclasses.replace(spec, fixed=(*fixed, ("sim.duration", float(args.duration))))
    base = read_base(spec)
    runs = plan_runs(spec, base)
    check_plan(spec, base, runs)
    out: Path = args.out if args.out is not None else Path("runs") / f"sweep-{spec.name}"
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: --out: exists and is not a directory")
    settings = len(runs) // len(spec.seeds)
    done = [r for r in runs if is_finished(out / r.run_id)]
    print(
        f"sweep {spec.name}: {settings} settings × {len(spec.seeds)} seeds = {len(runs)} runs "
        f"({len(runs) - len(done)} to run, {len(done)} already done) -> {out}",
        flush=True,
    )
    if args.plan:
        for r in runs:
            print(f"  {r.run_id} {r.label} (seed {r.seed})")
        return 0
    out.mkdir(parents=True, exist_ok=True)
    tasks = [
        Task(
            run_id=r.run_id, out_dir=str((out / r.run_id).resolve()), data=r.data, agents=r.agents,
            source=str(spec.mission), settings=dict(r.settings), seed=r.seed, plots=args.plots,
        )
        for r in runs
    ]
    from visswarm_fly.sweep.worker import run_one

    finished = {r.run_id for r in done}
    results: dict[str, Result] = {t.run_id: run_one(t) for t in tasks if t.run_id in finished}
    todo = [t for t in tasks if t.run_id not in finished]
    workers = args.workers or default_workers()
    labels = {r.run_id: r.label for r in runs}
    started = time.monotonic()
    interrupted = False
    try:
        for result in run_tasks(args.engine, todo, workers, args.address):
            results[result.run_id] = result
            count = len(results) - len(done)
            what = f"failed: {result.error}" if result.error else f"{result.seconds:.1f} s"
            print(f"[{count}/{len(todo)}] {result.run_id} {labels[result.run_id]}: {what}",
                  flush=True)
    except KeyboardInterrupt:
        interrupted = True
    ran = sum(1 for r in results.values() if r.ran and not r.error)
    write_csv(out / "sweep.csv", spec, runs, results)
    drawn = plot_png(out / "sweep.png", spec, runs, results)
    failed = [r for r in results.values() if r.error]
    elapsed = time.monotonic() - started
    print(
        f"sweep {spec.name}: {ran} run, {len(done)} already done, {len(failed)} failed"
        f"{', interrupted (run the same command again to resume)' if interrupted else ''}"
        f" in {elapsed:.1f} s on {args.engine} -> {out / 'sweep.csv'}"
        f"{', sweep.png (' + ', '.join(drawn) + ')' if drawn else ''}",
        flush=True,
    )
    if interrupted:
        return 130
    if failed:
        print(f"visswarm-fly sweep: {len(failed)} run(s) failed, first: {failed[0].run_id}: "
              f"{failed[0].error}", file=sys.stderr)
        return 1
    return 0
