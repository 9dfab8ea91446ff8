"""The ``workbench`` command line: run, list (bench and report come with the suites)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from controllers.params import describe_params
from workbench import __version__
from workbench.errors import ConfigError, RunError
from workbench.paths import resolve_config, scenario_files

DEFAULT_SCENARIO = "paper_a"


def _print_summary(summary: dict, out: Path) -> None:
    fell = summary["fell"]
    status = f"FELL at {summary['fall_time_s']:.3f} s ({summary['fall_reason']})" if fell else "no fall"
    t = summary["timing_us"]
    loco = t.get("footstep+com", t["locomotion"])
    print(f"{summary['scenario']}: {summary['locomotion']} + {summary['ik']} on {summary['plant']} ({summary['robot']})")
    print(f"  outcome      {status}; {summary['steps']} steps")
    print(
        f"  goal error   {summary['goal_error_m'] * 1e3:.1f} mm, {summary['goal_error_deg']:.2f} deg"
        f" ({'reached' if summary['goal_reached'] else 'not reached'})"
    )
    print(f"  ZMP tracking {summary['zmp_tracking_rms_m'] * 1e3:.2f} mm RMS")
    print(
        f"  compute      locomotion {loco['median']:.1f} us median, {loco['p99']:.1f} us p99;"
        f" cycle {t['cycle']['median']:.1f} us median"
    )
    print(f"  speed        {summary['real_time_factor']}x real time ({summary['wall_time_s']:.2f} s wall)")
    print(f"  written to   {out}")


def cmd_run(args: argparse.Namespace) -> int:
    from workbench.config import load_config
    from workbench.loop import simulate
    from workbench.metrics import summarize
    from workbench.outputs import fresh_run_dir, write_run

    path = resolve_config(args.config if args.config is not None else DEFAULT_SCENARIO)
    config = load_config(path, args.set or [])
    out = Path(args.out) if args.out else fresh_run_dir(Path("runs"), config.scenario.name)
    result = simulate(config)
    summary = summarize(result, config)
    write_run(out, config, result, summary, plots=not args.no_plots)
    if args.json:
        print(json.dumps({k: v for k, v in summary.items() if k != "footsteps"}, indent=2))
    else:
        _print_summary(summary, out)
    return 0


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
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="workbench", description="Biped walking control workbench.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run one simulation and write its results")
    run.add_argument("config", nargs="?", help=f"TOML file or bundled scenario name (default: {DEFAULT_SCENARIO})")
    run.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a setting")
    run.add_argument("--out", help="output folder (default: a fresh folder under runs/)")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    run.add_argument("--json", action="store_true", help="print the summary as JSON")
    run.set_defaults(func=cmd_run)
    lst = sub.add_parser("list", help="registered stages, robots and scenario files")
    lst.add_argument("--params", action="store_true", help="also every parameter with default and unit")
    lst.set_defaults(func=cmd_list)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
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
