"""Tests of the derived grid keys: the ``goals`` group's seeded random goal sequences."""

import json
import subprocess
import sys

import pytest

from tests.workbench.suites.conftest import write_suite
from workbench.cli import main
from workbench.errors import ConfigError
from workbench.suites.derived import apply_derived, random_goals
from workbench.suites.suite import expand, load_suite


def test_random_goals_stay_in_their_bounds_and_times_increase():
    """Every goal lies in the box and yaw range; the first is at 0 s, the others 0.3-3.0 s apart."""
    for seed in range(200):
        goals = random_goals(seed, count=4, reach=0.4, yaw=90.0, min_interval=0.3, max_interval=3.0)
        assert len(goals) == 4 and goals[0]["t"] == 0.0
        gaps = [b["t"] - a["t"] for a, b in zip(goals, goals[1:], strict=False)]
        assert all(0.3 - 1e-9 <= gap <= 3.0 + 1e-9 for gap in gaps)
        assert all(abs(g["x"]) <= 0.4 and abs(g["y"]) <= 0.4 and abs(g["yaw"]) <= 90.0 for g in goals)


def test_random_goals_are_the_same_in_another_process_and_differ_by_seed():
    """A seed draws the same goals in a fresh interpreter; two seeds draw different ones."""
    code = "from workbench.suites.derived import random_goals; print(random_goals(7))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == str(random_goals(7))
    assert random_goals(7) != random_goals(8)


def test_goals_group_replaces_the_scenario_goals():
    """Applied to the tables, the group sets scenario.goals to the drawn sequence."""
    data = {"scenario": {"goals": [{"t": 0.0, "x": 0.2, "y": 0.0, "yaw": 0.0}]}}
    apply_derived({"goals.seed": 3, "goals.count": 2, "goals.reach": 0.3}, data)
    assert data["scenario"]["goals"] == random_goals(3, count=2, reach=0.3)


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"goals.count": 2}, r"goals.seed: missing"),
        ({"goals.seed": 1.5}, r"goals.seed = 1.5: expected an integer"),
        ({"goals.seed": 1, "goals.count": 0}, r"goals.count = 0: expected an integer >= 1"),
        ({"goals.seed": 1, "goals.reach": float("nan")}, r"goals.reach = nan: expected a finite number"),
        ({"goals.seed": 1, "goals.max_interval": 0.1}, r"goals.max_interval = 0.1: must be >= goals.min"),
        ({"goals.seed": 1, "goals.min_interval": 0.0}, r"goals.min_interval = 0.0: must be > 0"),
        ({"goals.seed": 1, "goals.yaw": 270.0}, r"goals.yaw = 270.0: must be <= 180"),
    ],
)
def test_bad_goals_values_are_config_errors_naming_them(values, message):
    """A missing seed or a bad value is a ConfigError that names the key and the value."""
    with pytest.raises(ConfigError, match=message):
        apply_derived(values, {})


def test_unknown_goals_key_lists_the_valid_ones(tmp_path):
    """A grid key of the goals group that does not exist lists the group's keys."""
    valid = r"goals.radius: unknown key of goals; valid: goals.seed, goals.count"
    with pytest.raises(ConfigError, match=valid):
        load_suite(write_suite(tmp_path, grid='"goals.radius" = [1.0]'))


def test_a_seed_axis_expands_to_one_goal_sequence_per_seed(tmp_path):
    """A suite sweeping goals.seed has one run per seed, each with its seed's goals."""
    suite = load_suite(write_suite(tmp_path, grid='"goals.seed" = { from = 0, to = 4, step = 1 }'))
    runs = expand(suite, ["plant.kind=lipm"]).runs
    assert len(runs) == 5 and len({run.run_id for run in runs}) == 5
    for run in runs:
        ((_, label),) = run.params
        goals = run.tables["scenario"]["goals"]  # yaw through radians and back
        assert goals == [pytest.approx(goal, abs=1e-12) for goal in random_goals(int(label))]


def test_run_takes_derived_keys_in_set(tmp_path, capsys):
    """`run --set goals.seed=N` walks seed N's goals; push.* adds the push; a bad key is one line."""
    argv = ["run", "--set", "plant.kind=lipm", "--set", "scenario.duration=0.3", "--no-plots", "--json"]
    assert main([*argv, "--set", "goals.seed=4", "--set", "push.magnitude=1.0", "--set", "push.direction=90",
                 "--set", "push.t=0.1", "--out", str(tmp_path / "run")]) == 0  # fmt: skip
    scenario = json.loads((tmp_path / "run" / "summary.json").read_text())["config"]["scenario"]
    assert scenario["goals"] == [pytest.approx(goal, abs=1e-12) for goal in random_goals(4)]
    (push,) = scenario["pushes"]
    assert push == {"t": 0.1, "impulse": [pytest.approx(0.0, abs=1e-12), 1.0], "duration": 0.1}
    capsys.readouterr()
    assert main([*argv, "--set", "goals.sed=4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "goals.sed: unknown key of goals; valid: goals.seed" in err[0]


def test_a_bench_set_of_a_derived_key_wins_over_the_grid(tmp_path):
    """`--set goals.seed=5` on a suite sweeping goals.seed gives seed 5's goals to every run (one left)."""
    suite = load_suite(write_suite(tmp_path, grid='"goals.seed" = [1, 2]'))
    expansion = expand(suite, ["plant.kind=lipm", "goals.seed=5"])
    (run,) = expansion.runs
    assert expansion.duplicates == 1
    assert run.tables["scenario"]["goals"] == [pytest.approx(goal, abs=1e-12) for goal in random_goals(5)]
