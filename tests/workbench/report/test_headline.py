"""The README's headline table is the one the committed results give (regenerated and compared)."""

from __future__ import annotations

from pathlib import Path

import pytest

from workbench.report.headline import (
    END,
    START,
    headline_markdown,
    headline_rows,
    readme_block,
    update_readme,
)

ROOT = Path(__file__).resolve().parents[3]


def test_the_readme_headline_table_matches_the_committed_results():
    """Regenerating the table from results/ gives the README's block, character for character."""
    results = ROOT / "results"
    if not results.is_dir():
        pytest.skip("no committed results/ in this checkout")
    assert readme_block(ROOT / "README.md") == headline_markdown(results)


def test_update_rewrites_only_the_block(tmp_path):
    """update_readme replaces the text between the markers and nothing else."""
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\n{START}\nold table\n{END}\n\nafter\n")
    (tmp_path / "results").mkdir()
    assert update_readme(readme, tmp_path / "results")
    text = readme.read_text()
    assert text.startswith("# title\n\n") and text.endswith(f"{END}\n\nafter\n")
    assert "old table" not in text and "| stack | plant |" in text
    assert not update_readme(readme, tmp_path / "results")  # unchanged the second time


def test_the_spread_column_counts_the_goals_reached_and_the_falls(tmp_path):
    """A ``spread`` suite gives per stack and plant the goals reached out of the runs, and the falls."""
    import csv

    from workbench.suites.results import COLUMNS, RESULTS_NAME

    folder = tmp_path / "results" / "spread"
    folder.mkdir(parents=True)
    outcomes = {"rail-zmp": ["reached", "reached", "reached"], "preview": ["reached", "fell", "walked"]}
    with open(folder / RESULTS_NAME, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for stack, runs in outcomes.items():
            for i, outcome in enumerate(runs):
                writer.writerow({
                    "run_id": f"{stack}-{i}", "suite": "spread", "stack": stack, "plant": "pybullet",
                    "robot": "mighty", "scenario": "spread", "seed": 0, "params": f'{{"goal": {i}}}',
                    "outcome": outcome, "success": int(outcome == "reached"), "fell": int(outcome == "fell"),
                })  # fmt: skip
    rows = {row[0]: row for row in headline_rows(tmp_path / "results")}
    assert rows["rail-zmp"][4] == "3/3, 0 fell"
    assert rows["preview"][4] == "1/3, 1 fell"
    assert rows["rail-zmp"][3] == "-"  # no goal-change suite published
