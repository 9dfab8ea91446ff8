"""Publish benchmark results folders into ``results/``: reports, compressed results, an index.

For each results folder given (written by ``workbench bench --out``) this copies it to
``results/<suite>/``, builds its report there (``report/report.md``, ``report/report.html``,
the figures and the animations the suite asks for), compresses ``results.csv`` to
``results.csv.gz``, leaves the per-run traces out (the report's figures hold them) and writes
``results/README.md``: per suite, its runs, the commit and the command that regenerates it,
and the bench's wall time when a ``bench.time`` file (the output of
``/usr/bin/time -f "%e s wall"``) sits in the folder. Then regenerate the README's
headline table with ``workbench report --headline results --update-readme README.md``.

Usage:
    python scripts/publish_results.py runs/bench/paper runs/bench/goal-change ...
"""

from __future__ import annotations

import argparse
import gzip
import shutil
import sys
import tempfile
from pathlib import Path

from workbench.errors import ConfigError
from workbench.report.build import build_report
from workbench.report.data import load_results
from workbench.suites.results import RESULTS_NAME
from workbench.suites.tally import tally

ROOT = Path(__file__).resolve().parents[1]
MAX_COMPRESSED = 5_000_000  # [B] a larger results file is left out (the report stays)


def publish(source: Path, results: Path) -> Path:
    """Copy ``source`` to ``results/<suite>``, report it, compress its results; the new folder."""
    data = load_results(source)
    if len(data.suites) != 1:
        raise SystemExit(f"{source}: expected one suite, found {[s.name for s in data.suites]}")
    target = results / data.suites[0].name
    if target.resolve() != source.resolve():
        with tempfile.TemporaryDirectory() as keep:
            animations = target / "report" / "animations"  # kept: rendering them simulates again
            if animations.is_dir():
                shutil.move(animations, Path(keep) / "animations")
            if target.exists():
                shutil.rmtree(target)
            shutil.copytree(source, target)
            if (Path(keep) / "animations").is_dir():
                (target / "report").mkdir(parents=True, exist_ok=True)
                shutil.move(Path(keep) / "animations", animations)
    build_report(target, target / "report", animations=True)
    shutil.rmtree(target / "traces", ignore_errors=True)  # drawn in the report; the bench writes them again
    csv = target / RESULTS_NAME
    if csv.exists():
        packed = target / (RESULTS_NAME + ".gz")
        with csv.open("rb") as raw, packed.open("wb") as file:  # mtime 0: the same bytes each time
            with gzip.GzipFile(fileobj=file, mode="wb", compresslevel=9, mtime=0) as out:
                shutil.copyfileobj(raw, out)
        csv.unlink()
        if packed.stat().st_size > MAX_COMPRESSED:
            packed.unlink()
            print(f"{target}: results too large to commit; report only", file=sys.stderr)
    return target


def _command(session: dict) -> str:
    words = ["workbench", *session.get("command", [])[1:]]
    out = []
    for i, word in enumerate(words):
        if i > 0 and words[i - 1] == "--out":
            word = f"results/{session.get('suite')}"  # where the published copy lives
        out.append(f"'{word}'" if any(c in word for c in ' "[]{}') else word)
    return " ".join(out)


def index(results: Path) -> str:
    """``results/README.md``: every published suite with its size, commit, command and wall time."""
    lines = [
        "# Published results",
        "",
        "Each folder holds one suite's report (`report/report.md`, `report/report.html`), its results",
        "(`results.csv.gz`) and the bench's records (`suites/`, `sessions.jsonl`). Regenerate one with",
        "its command, then `python scripts/publish_results.py results/<suite>` and",
        "`workbench report --headline results --update-readme README.md`.",
        "",
        "| suite | runs | success | commit | CPU | bench wall time | command |",
        "|---|---|---|---|---|---|---|",
    ]
    for folder in sorted(p for p in results.iterdir() if p.is_dir()):
        try:
            data = load_results(folder)
        except ConfigError:  # not a results folder
            continue
        for suite in data.suites:
            sessions = [s for s in data.sessions if s.get("suite") == suite.name]
            last = sessions[-1] if sessions else {}
            env = last.get("environment") or {}
            total = tally(list(suite.rows))
            successes = sum(t.successes for t in total)
            runs = sum(t.runs for t in total)
            timing = folder / "bench.time"
            wall = timing.read_text().strip() if timing.exists() else "-"
            lines.append(
                f"| [{suite.name}]({folder.name}/report/report.md) | {runs} | {successes}/{runs} | "
                f"{env.get('commit', '-')} | {env.get('cpu', '-')}, {env.get('cores', '-')} cores | {wall} | "
                f"`{_command(last)}` |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path, help="results folders written by `workbench bench`")
    parser.add_argument("--results", type=Path, default=ROOT / "results", help="the published folder")
    args = parser.parse_args()
    args.results.mkdir(exist_ok=True)
    for folder in args.folders:
        print(f"published {publish(folder, args.results)}")
    (args.results / "README.md").write_text(index(args.results))
    print(f"wrote {args.results / 'README.md'}")


if __name__ == "__main__":
    main()
