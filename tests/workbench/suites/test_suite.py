"""Tests of suite files: expansion, stable ids, overrides, errors."""

import subprocess
import sys

import pytest

from tests.workbench.suites.conftest import write_suite
from workbench.cli import main
from workbench.errors import ConfigError
from workbench.paths import suite_files
from workbench.suites.suite import expand, load_suite


def test_expansion_is_the_product_of_the_grid(tmp_path):
    """Three change times x two second goals x two seeds give twelve distinct runs."""
    grid = (
        '"scenario.goals[1].t" = { from = 0.3, to = 0.5, step = 0.1 }\n'
        '"scenario.goals[1]" = { a = { x = 0.1, y = 0.05, yaw = 10.0 },'
        " b = { x = 0.0, y = 0.0, yaw = 90.0 } }"
    )
    suite = load_suite(write_suite(tmp_path, grid=grid, extra="seeds = [0, 1]"))
    runs = expand(suite).runs
    assert len(runs) == 12 and len({r.run_id for r in runs}) == 12
    run = next(r for r in runs if dict(r.params) == {"scenario.goals[1].t": "0.4", "scenario.goals[1]": "b"})
    goal = run.tables["scenario"]["goals"][1]
    assert (goal["t"], goal["yaw"]) == (0.4, pytest.approx(90.0))


def test_ids_are_stable_across_processes(tmp_path):
    """The run ids are the same when another Python process expands the same suite."""
    path = write_suite(tmp_path)
    ids = [r.run_id for r in expand(load_suite(path)).runs]
    code = (
        "from workbench.suites.suite import expand, load_suite; "
        f"print(' '.join(r.run_id for r in expand(load_suite({str(path)!r})).runs))"
    )
    other = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={"PYTHONHASHSEED": "123", "PATH": ""},
    )
    assert other.stdout.split() == ids


def test_overrides_change_ids_and_collapse_duplicates(tmp_path):
    """An override changes every id; forcing the swept item to one value leaves one run."""
    suite = load_suite(write_suite(tmp_path))
    base = {r.run_id for r in expand(suite).runs}
    changed = {r.run_id for r in expand(suite, ["scenario.duration=1.5"]).runs}
    assert not base & changed
    forced = expand(suite, ["scenario.goals=[{t=0.0,x=0.1,y=0.0,yaw=0.0}]"])
    assert len(forced.runs) == 1 and forced.duplicates == 2


def test_unknown_stack_lists_valid_names(tmp_path):
    """A stack that is not registered is a one-line ConfigError listing the valid ones."""
    path = write_suite(tmp_path)
    path.write_text(path.read_text().replace('stacks = ["rail-zmp"]', 'stacks = ["rail-zpm"]'))
    with pytest.raises(ConfigError, match=r"unknown stack 'rail-zpm'; valid: rail-zmp") as info:
        load_suite(path)
    assert "\n" not in str(info.value)


def test_bad_grid_section_and_key_are_config_errors(tmp_path):
    """A grid path outside the config sections, or a bad [suite] key, is a ConfigError."""
    with pytest.raises(ConfigError, match="section one of"):
        load_suite(write_suite(tmp_path, grid='"sceanrio.duration" = [1.0]'))
    with pytest.raises(ConfigError, match=r"suite.worker: unknown key; valid: name"):
        load_suite(write_suite(tmp_path, extra="worker = 2"))
    with pytest.raises(ConfigError, match=r"push.force: unknown key of push; valid: push.magnitude"):
        load_suite(write_suite(tmp_path, grid='"push.force" = [1.0]'))


def test_cli_exits_with_2_on_a_bad_suite(tmp_path, capsys):
    """`workbench bench` on a bad suite prints one error line and exits with code 2."""
    path = write_suite(tmp_path, grid='"scenario.duration" = [-1.0]')
    assert main(["bench", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scenario.duration" in err[0]


def test_cli_summary_gives_each_success_rate_its_interval(tmp_path, capsys):
    """The bench summary prints each stack's success rate with its 95 % Wilson interval."""
    path = write_suite(tmp_path, grid='"scenario.duration" = [0.2, 0.3]')
    assert main(["bench", str(path), "--no-progress", "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "95% interval" in out
    line = next(line for line in out.splitlines() if line.split()[:2] == ["rail-zmp", "lipm"])
    assert "0.0-65.8%" in line  # no success of 2 runs (too short to reach): Wilson's upper bound 65.8 %


@pytest.mark.parametrize("path", suite_files(), ids=lambda p: p.stem)
def test_shipped_suites_expand(path):
    """Every shipped suite has a description and expands on lipm; goal-change has >= 500 runs per stack."""
    suite = load_suite(path)
    assert suite.description
    runs = expand(suite, ["plant.kind=lipm"]).runs
    assert runs
    if suite.name == "goal-change":
        per_stack = len(runs) / len(suite.stacks)
        times = {float(dict(r.params)["scenario.goals[1].t"]) for r in runs}
        assert per_stack >= 500 and max(times) - min(times) >= 1.6 - 1e-9


PUBLISHED = sorted((suite_files()[0].parent / "published").glob("*.toml"))


def test_the_published_suites_are_the_bundled_ones_on_coarser_grids():
    """Each published suite (results/) keeps its bundled suite's name, base, report and stacks, on
    the same grid or a coarser one."""
    assert {p.stem for p in PUBLISHED} == {
        "goal-change",
        "goal-random",
        "push",
        "responsiveness",
        "timing",
        "paper",
        "spread",
    }
    bundled = {p.stem: p for p in suite_files()}
    for path in PUBLISHED:
        suite, original = load_suite(path), load_suite(bundled[path.stem])
        assert suite.name == original.name and suite.description
        assert set(suite.stacks) >= set(original.stacks)
        assert suite.base == original.base
        assert {k: v for k, v in suite.report.items() if k != "animations"} == original.report
        assert set(suite.plants) <= {"lipm", "pybullet", "mujoco"}
        # the grid per stack: the same or coarser (a published suite may run more stacks)
        published, full = (
            len(expand(s, ["plant.kind=lipm"]).runs) / len(s.stacks) for s in (suite, original)
        )
        assert 0 < published <= full
