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


@pytest.mark.parametrize(("suite", "column"), [("spread", 4), ("goal-random", 5)])
def test_the_spread_and_random_goal_columns_count_the_goals_reached_and_the_falls(tmp_path, suite, column):
    """``spread`` and ``goal-random`` give per stack and plant the runs reached out of all, and the falls."""
    import csv

    from workbench.suites.results import COLUMNS, RESULTS_NAME

    folder = tmp_path / "results" / suite
    folder.mkdir(parents=True)
    outcomes = {"rail-zmp": ["reached", "reached", "reached"], "preview": ["reached", "fell", "walked"]}
    with open(folder / RESULTS_NAME, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for stack, runs in outcomes.items():
            for i, outcome in enumerate(runs):
                writer.writerow({
                    "run_id": f"{stack}-{i}", "suite": suite, "stack": stack, "plant": "pybullet",
                    "robot": "mighty", "scenario": suite, "seed": 0, "params": f'{{"goal": {i}}}',
                    "outcome": outcome, "success": int(outcome == "reached"), "fell": int(outcome == "fell"),
                })  # fmt: skip
    rows = {row[0]: row for row in headline_rows(tmp_path / "results")}
    assert rows["rail-zmp"][column] == "3/3, 0 fell"
    assert rows["preview"][column] == "1/3, 1 fell"
    assert rows["rail-zmp"][3] == "-"  # no goal-change suite published
    assert rows["rail-zmp"][9 - column] == "-"  # nor the other of the two
