"""The ``workbench`` command line: run, list, bench (suites) and report."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from controllers.params import describe_params
from workbench import __version__
from workbench.errors import ConfigError, RunError
from workbench.paths import profile_files, resolve_config, scenario_files

DEFAULT_SCENARIO = "paper_a"


def _print_summary(summary: dict, out: Path) -> None:
    outcome = summary["outcome"]
    if outcome == "fell":
        status = f"FELL at {summary['fall_time_s']:.3f} s ({summary['fall_reason']})"
    elif outcome == "stalled":
        status = f"STALLED at {summary['stall_time_s']:.3f} s ({summary['stall_reason']})"
    else:
        status = f"{outcome}, no fall"
    t = summary["timing_us"]
    loco = t.get("footstep+com", t["locomotion"])
    profile = summary["profile"] or "no profile"
    print(
        f"{summary['scenario']}: {summary['locomotion']} + {summary['stabilizer']} + {summary['ik']} "
        f"on {summary['plant']} ({summary['robot']}, {profile})"
    )
    print(f"  outcome      {status}; {summary['steps']} steps")
    print(
        f"  goal error   {summary['goal_error_m'] * 1e3:.1f} mm, {summary['goal_error_deg']:.2f} deg"
        f" ({'reached' if summary['goal_reached'] else 'not reached'})"
    )
    print(f"  ZMP tracking {summary['zmp_tracking_rms_m'] * 1e3:.2f} mm RMS")
    if summary["touchdown_cp_error_max_m"] is not None:
        print(
            f"  touchdowns   capture point {summary['touchdown_cp_error_rms_m'] * 1e3:.1f} mm RMS,"
            f" {summary['touchdown_cp_error_max_m'] * 1e3:.1f} mm max from the landed sole's centre;"
            f" {summary['touchdown_cp_outside_max_m'] * 1e3:.1f} mm max outside both soles"
        )
    print(
        f"  compute      locomotion {loco['median']:.1f} us median, {loco['p99']:.1f} us p99;"
        f" cycle {t['cycle']['median']:.1f} us median"
    )
    if "control" in t:
        ratio = t["control"]["median"] / t["physics"]["median"] if t["physics"]["median"] else float("nan")
        print(
            f"  control      {t['control']['median']:.1f} us median without the physics step"
            f" ({t['physics']['median']:.1f} us, ratio {ratio:.2f});"
            f" stabilizer {t['stabilizer']['median']:.1f} us, IK {t['ik']['median']:.1f} us"
            f" ({'compiled' if summary.get('control_cycle') == 'compiled' else 'interpreted'} cycle)"
        )
    print(f"  speed        {summary['real_time_factor']}x real time ({summary['wall_time_s']:.2f} s wall)")
    print(f"  written to   {out}")


def cmd_run(args: argparse.Namespace) -> int:
    from workbench.config import load_config
    from workbench.loop import simulate
    from workbench.metrics import summarize
    from workbench.outputs import fresh_run_dir, write_run
    from workbench.suites.derived import apply_overrides

    if args.results is not None or args.run_id is not None:
        config = _config_of_results_run(args)
    else:
        path = resolve_config(args.config if args.config is not None else DEFAULT_SCENARIO)
        config = load_config(path, then=lambda data: apply_overrides(data, args.set or []))
    out = Path(args.out) if args.out else fresh_run_dir(Path("runs"), config.scenario.name)
    result = simulate(config)
    summary = summarize(result, config)
    write_run(out, config, result, summary, plots=not args.no_plots)
    if args.video:
        if result.keyframes:
            from workbench.report.video import render_video

            render_video(
                config.robot, result.keyframes, result.trace, list(config.scenario.goals), result.footsteps,
                out / "run.mp4",
            )  # fmt: skip
        else:
            print(
                f"workbench: note: plant {config.plant.kind!r} records no poses; no animation",
                file=sys.stderr,
            )
    if args.snapshots:
        if result.keyframes:
            from workbench.report.snapshots import render_strip

            render_strip(
                config.robot, result.keyframes, result.trace, list(config.scenario.goals), result.footsteps,
                out / "snapshots.png",
            )  # fmt: skip
        else:
            print(
                f"workbench: note: plant {config.plant.kind!r} records no poses; no snapshots",
                file=sys.stderr,
            )
    if args.json:
        print(json.dumps({k: v for k, v in summary.items() if k != "footsteps"}, indent=2))
    else:
        _print_summary(summary, out)
    return 0


def _config_of_results_run(args: argparse.Namespace):
    """The configuration of the results folder's run ``--run-id`` (a prefix will do), ``--set`` on top."""
    import copy

    from workbench.config import build_config
    from workbench.suites.derived import apply_overrides
    from workbench.suites.replay import find_run

    if args.results is None or args.run_id is None:
        raise ConfigError("--results DIR and --run-id ID go together (a run of a results folder)")
    if args.config is not None:
        raise ConfigError(f"{args.config}: give a configuration or --results/--run-id, not both")
    spec, row = find_run(Path(args.results), args.run_id)
    tables = copy.deepcopy(spec.tables)
    apply_overrides(tables, args.set or [])
    params = ", ".join(f"{k}={v}" for k, v in spec.params)
    print(
        f"run {spec.run_id} of suite {spec.suite}: {spec.stack} on {spec.plant}, {spec.scenario}"
        + (f" ({params})" if params else "")
        + f"; in the results: {row.get('outcome')}"
        + (f" (with {len(args.set)} --set on top)" if args.set else "")
    )
    return build_config(tables, source=f"{args.results}:{spec.run_id}")


def cmd_list(args: argparse.Namespace) -> int:
    import controllers
    from controllers.stacks import STACKS
    from robots import ROBOTS
    from workbench.plants import PLANTS

    groups = [
        ("locomotion stacks", STACKS),
        ("locomotion stages", controllers.LOCOMOTION_STAGES),
        ("footstep stages", controllers.FOOTSTEP_STAGES),
        ("COM stages", controllers.COM_STAGES),
        ("stabilizers", controllers.STABILIZERS),
        ("IK stages", controllers.IK_STAGES),
        ("plants", PLANTS),
    ]
    for title, registry in groups:
        print(f"{title}:")
        for name in registry.names():
            entry = registry.get(name)
            print(f"  {name:16s} {entry.summary}")
            if args.params and hasattr(entry, "Params"):
                for key, default, unit, doc in describe_params(entry.Params):
                    print(f"      {key} = {default} [{unit}]  {doc}")
        for name, reason in registry.unavailable().items():
            print(f"  {name:16s} (unavailable: {reason})")
    print("robots:")
    for name, robot in ROBOTS.items():
        print(f"  {name:16s} {robot.description}")
    print("scenarios:")
    for path in scenario_files():
        print(f"  {path.stem:16s} {path}")
    print("profiles (one per plant and robot, taken by default; profile.name selects another or none):")
    from workbench.config import profile_summary

    width = max(16, *(len(path.stem) for path in profile_files()))
    for path in profile_files():
        print(f"  {path.stem:{width}s} {profile_summary(path)}")
        if args.params:
            print(f"      ({path})")
            for line in path.read_text().splitlines():
                if line.strip() and not line.lstrip().startswith("#"):
                    print(f"      {line}")
    return 0


def _print_tallies(rows: list[dict]) -> None:
    from workbench.suites.stats import interval_text
    from workbench.suites.tally import tally

    print(
        f"  {'stack':18s} {'plant':10s} {'runs':>5s} {'success':>8s} {'95% interval':>13s} {'fell':>5s} "
        f"{'stalled':>7s} {'failed':>6s} {'cp err max':>10s} {'wall/run':>9s}"
    )
    for t in tally(rows):
        wall = f"{t.median_wall_s:.2f} s" if t.median_wall_s is not None else "-"
        cp = f"{1e3 * t.cp_error_max_m:.1f} mm" if t.cp_error_max_m is not None else "-"
        interval = interval_text(t.successes, t.runs)
        print(
            f"  {t.stack:18s} {t.plant:10s} {t.runs:5d} {100 * t.success_rate:7.1f}% {interval:>13s} "
            f"{t.fell:5d} {t.stalled:7d} {t.failed:6d} {cp:>10s} {wall:>9s}"
        )


def cmd_bench(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from workbench.suites.executors import open_backend
    from workbench.suites.results import read_rows
    from workbench.suites.runner import run_suite
    from workbench.suites.suite import expand, load_suite

    path = resolve_config(args.suite, kind="suites")
    overrides = args.set or []
    suite = load_suite(path, overrides)
    expansion = expand(suite, overrides)
    out = Path(args.out) if args.out else Path("runs") / "bench" / suite.name
    for note in suite.notes:
        print(f"note: {note}")
    in_process = suite.executor == "in-process"
    if in_process and (args.workers or args.scheduler):
        print(
            f'note: suite {suite.name} runs in-process (executor = "in-process"); '
            "--workers/--scheduler ignored"
        )
    if args.dry_run:
        print(
            f"{suite.name}: {len(expansion.runs)} runs "
            f"({expansion.duplicates} duplicates after --set removed)"
        )
        for spec in expansion.runs[:10]:
            params = ", ".join(f"{k}={v}" for k, v in spec.params)
            print(f"  {spec.run_id} {spec.stack} {spec.plant} {spec.scenario} seed={spec.seed} {params}")
        return 0
    backend = open_backend(args.workers, args.scheduler, in_process)
    bars: list = []

    def on_start(progress) -> None:
        print(
            f"{suite.name}: {progress.planned} runs, {progress.skipped} already in {out}, "
            f"{progress.to_run} to run on {backend.description}"
        )
        bars.append(
            tqdm(total=progress.to_run, unit="run", dynamic_ncols=True, disable=args.no_progress or None)
        )

    def on_row(progress, row) -> None:
        bar = bars[0]
        bar.set_postfix(done=progress.done, failed=progress.failed, left=progress.left, refresh=False)
        bar.update(1)

    try:
        result = run_suite(expansion, out, backend, on_start, on_row, command=args.argv)
    except KeyboardInterrupt:
        if bars:
            bars[0].close()
        backend.close(cancel=True)
        print(f"interrupted; the finished runs are in {out} (run the same command to go on)", file=sys.stderr)
        return 130
    finally:
        if bars:
            bars[0].close()
    backend.close()
    p = result.progress
    print(
        f"{suite.name}: {p.done} runs in {p.elapsed:.1f} s ({p.failed} failed), "
        f"{p.skipped} skipped (already done);"
        f" results in {out / 'results.csv'}"
    )
    ids = {spec.run_id for spec in expansion.runs}
    rows = [r for r in read_rows(out) if r["suite"] == suite.name and r["run_id"] in ids]
    _print_tallies(rows)
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from workbench.report.build import build_report

    if args.headline:
        from workbench.report.headline import headline_markdown, update_readme

        root = Path(args.results)
        if not root.is_dir():
            raise ConfigError(f"{root}: no such folder of results folders")
        if args.update_readme:
            changed = update_readme(Path(args.update_readme), root)
            print(f"{args.update_readme}: headline table {'updated' if changed else 'unchanged'}")
        else:
            print(headline_markdown(root))
        return 0
    files = build_report(Path(args.results), Path(args.out) if args.out else None, animations=args.animations)
    for kind, path in files.items():
        print(f"{kind:9s} {path}")
    return 0


def cmd_compile(args: argparse.Namespace) -> int:
    from controllers import compiled
    from workbench import compile as build

    if args.clean:
        removed = build.clean()
        print(f"removed {len(removed)} file(s) of the compiled cycle" if removed else "nothing compiled")
        return 0
    if not args.status:
        seconds, log = build.build()
        print(f"compiled {len(build.MODULES)} modules in {seconds:.0f} s (log: {log})")
    state, _ = compiled.check()
    print(f"compiled cycle: {state}")
    if state != "absent":
        loaded = build.loaded_from()
        for module, how in loaded.items():
            print(f"  {module:34s} {how}")
        if not args.status and any(how == "source" for how in loaded.values()):
            raise RunError("workbench compile: some modules still load from their sources (see above)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="workbench", description="Biped walking control workbench.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run one simulation and write its results")
    run.add_argument(
        "config", nargs="?", help=f"TOML file or bundled scenario name (default: {DEFAULT_SCENARIO})"
    )
    run.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a setting")
    run.add_argument("--out", help="output folder (default: a fresh folder under runs/)")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    run.add_argument("--json", action="store_true", help="print the summary as JSON")
    run.add_argument(
        "--snapshots",
        action="store_true",
        help="also snapshots.png: the robot at six instants (pybullet, mujoco)",
    )
    run.add_argument(
        "--video", action="store_true", help="also run.mp4 (or run.webp without ffmpeg): the run animated"
    )
    run.add_argument(
        "--results",
        metavar="DIR",
        help="with --run-id: simulate again a run of this results folder (workbench bench --out)",
    )
    run.add_argument(
        "--run-id", metavar="ID", help="the run's id in DIR/results.csv (its first column; a prefix will do)"
    )
    run.set_defaults(func=cmd_run)
    lst = sub.add_parser("list", help="registered stages, robots and scenario files")
    lst.add_argument("--params", action="store_true", help="also every parameter with default and unit")
    lst.set_defaults(func=cmd_list)
    bench = sub.add_parser("bench", help="run a benchmark suite, appending rows to a results file")
    bench.add_argument("suite", help="suite TOML file or bundled suite name (benchmarks/suites/)")
    bench.add_argument("--out", help="results folder (default: runs/bench/<suite name>)")
    bench.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    bench.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on the Dask cluster at this scheduler address"
    )
    bench.add_argument(
        "--set",
        action="append",
        metavar="SECTION.KEY=VALUE",
        help="override a setting of every run (or suite.KEY)",
    )
    bench.add_argument("--dry-run", action="store_true", help="only expand the suite and print the run count")
    bench.add_argument("--no-progress", action="store_true", help="no progress bar")
    bench.set_defaults(func=cmd_bench)
    report = sub.add_parser(
        "report", help="write the Markdown and HTML comparison report of a results folder"
    )
    report.add_argument("results", help="results folder written by `workbench bench`")
    report.add_argument("--out", help="report folder (default: <results>/report)")
    report.add_argument(
        "--headline",
        action="store_true",
        help="print the headline table of the results folders under RESULTS (the published results/)",
    )
    report.add_argument("--update-readme", metavar="README", help="with --headline: rewrite README's table")
    report.add_argument(
        "--animations",
        action="store_true",
        help="also render the animations the suites ask for ([report] animations; runs them again)",
    )
    report.set_defaults(func=cmd_report)
    comp = sub.add_parser(
        "compile",
        help="compile the control cycle's hot modules with mypyc (extra 'compiled'); the same traces, faster",
    )
    comp.add_argument("--clean", action="store_true", help="remove the compiled modules: run the sources")
    comp.add_argument("--status", action="store_true", help="only tell whether the cycle runs compiled")
    comp.set_defaults(func=cmd_compile)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = ["workbench", *(sys.argv[1:] if argv is None else argv)]  # as recorded in sessions.jsonl
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"workbench: error: {exc}", file=sys.stderr)
        return 2
    except RunError as exc:
        print(f"workbench: run failed: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
