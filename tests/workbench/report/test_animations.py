"""Tests of the report's animations: which runs are chosen, and a chosen run rendered again."""

from __future__ import annotations

import pytest

from workbench.errors import ConfigError
from workbench.report.animations import caption, choose
from workbench.report.data import SuiteData
from workbench.suites.replay import recorded_overrides


def _row(stack: str, run_id: str, **fields) -> dict:
    base = {"stack": stack, "run_id": run_id, "plant": "pybullet", "scenario": "goal_change", "params": {},
            "outcome": "reached", "success": True, "fell": False, "goal_error_m": 0.005,
            "time_to_reach_s": 6.0}  # fmt: skip
    return {**base, **fields}


def _suite(rows: list[dict], animations) -> SuiteData:
    return SuiteData("s", {"report": {"animations": animations}}, tuple(rows))


def test_worst_is_the_earliest_fall_then_the_largest_miss_then_the_slowest():
    rows = [
        _row("a", "a1", outcome="fell", success=False, fell=True, fall_time_s=5.0),
        _row("a", "a2", outcome="fell", success=False, fell=True, fall_time_s=2.5),
        _row("a", "a3", outcome="walked", success=False, goal_error_m=0.3),
        _row("b", "b1", outcome="walked", success=False, goal_error_m=0.05),
        _row("b", "b2", outcome="walked", success=False, goal_error_m=0.20),
        _row("c", "c1", time_to_reach_s=4.0),
        _row("c", "c2", time_to_reach_s=9.0),
        _row("c", "c3", plant="mujoco", outcome="fell", success=False, fell=True, fall_time_s=1.0),
        _row("d", "d1", outcome="error", success=False),
    ]
    chosen = choose(_suite(rows, {"worst": True, "plant": "pybullet"}))
    assert [r["run_id"] for r in chosen] == ["a2", "b2", "c2"]
    assert "fell at 2.50 s" in caption(chosen[0])
    assert "200 mm from the goal" in caption(chosen[1])


def test_stacks_gives_every_scenario_of_those_stacks_on_the_plant():
    rows = [_row(s, f"{s}{p}", scenario=p, plant=pl) for s in ("x", "y") for p in ("paper_b", "paper_a")
            for pl in ("pybullet", "mujoco")]  # fmt: skip
    chosen = choose(_suite(rows, {"stacks": ["y"]}))  # the first plant that records poses
    assert [(r["stack"], r["scenario"], r["plant"]) for r in chosen] == [
        ("y", "paper_a", "pybullet"), ("y", "paper_b", "pybullet"),
    ]  # fmt: skip
    assert choose(_suite(rows, None)) == []
    with pytest.raises(ConfigError, match="animations must be a table"):
        choose(_suite(rows, ["y"]))


def test_overrides_are_read_back_from_the_recorded_command():
    command = [
        "workbench",
        "bench",
        "x.toml",
        "--set",
        "plant.kind=lipm",
        '--set=suite.stacks="all"',
        "--out",
        "o",
    ]
    assert recorded_overrides(command) == ["plant.kind=lipm", 'suite.stacks="all"']


def test_a_chosen_run_is_simulated_again_and_embedded(tmp_path):
    """A one-run suite on pybullet: `report --animations` renders it; the page references it."""
    pytest.importorskip("pybullet")
    pytest.importorskip("placo")
    from PIL import Image

    from workbench.cli import main

    suite = tmp_path / "tiny.toml"
    suite.write_text(
        '[suite]\nname = "tiny"\ndescription = "one short run"\nstacks = ["rail-zmp"]\n'
        'plants = ["pybullet"]\nscenarios = ["paper_a"]\nexecutor = "in-process"\n'
        '[report]\nanimations = { stacks = ["rail-zmp"] }\n'
    )
    results, report = tmp_path / "results", tmp_path / "report"
    assert (
        main(["bench", str(suite), "--set", "scenario.duration=1.0", "--no-progress", "--out", str(results)])
        == 0
    )
    assert main(["report", str(results), "--out", str(report)]) == 0  # without the option: none rendered
    assert not list(report.glob("animations/*"))
    assert main(["report", str(results), "--out", str(report), "--animations"]) == 0
    files = list((report / "animations").glob("tiny-*"))
    assert len(files) == 1
    if files[0].suffix == ".webp":
        assert Image.open(files[0]).n_frames == round(1.0 / 0.05) + 1
    assert f"animations/{files[0].name}" in (report / "report.html").read_text()
    assert f"animations/{files[0].name}" in (report / "report.md").read_text()


def test_the_plants_that_record_poses_say_so():
    """records_poses (what the animations choose from) is set exactly where keyframes are kept."""
    import dataclasses

    from workbench.plants import PLANTS

    for name in PLANTS.names():
        plant = PLANTS.get(name)
        keeps = any(f.name == "keyframe_period" for f in dataclasses.fields(plant.Params))
        assert plant.records_poses == keeps, name
    assert not PLANTS.get("lipm").records_poses
