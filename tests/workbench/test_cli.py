"""Tests of the command line: outputs written, summaries, clear errors, exit codes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from workbench.cli import main


def test_run_writes_summary_trace_and_plots(tmp_path, capsys):
    """`workbench run` writes summary.json, trace.csv and the x-y plot, and prints a summary."""
    out = tmp_path / "run"
    code = main(["run", "paper_b", "--set", "plant.kind=lipm", "--out", str(out)])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "locomotion", "plant", "robot", "scenario", "fell", "fall_time_s", "fall_reason", "goal_error_m",
        "goal_error_deg", "steps", "footsteps", "timing_us", "sim_time_s", "wall_time_s", "real_time_factor",
    ):  # fmt: skip
        assert key in summary
    assert summary["scenario"] == "paper_b" and summary["plant"] == "lipm"
    for stage in ("footstep", "com", "locomotion", "plant", "cycle"):
        assert set(summary["timing_us"][stage]) == {"median", "p99", "max"}
    assert set(summary["footsteps"][0]) == {
        "t_s",
        "foot",
        "x_m",
        "y_m",
        "yaw_deg",
        "cp_error_m",
        "cp_outside_m",
    }
    assert summary["outcome"] == "reached" and summary["touchdown_cp_error_max_m"] < 1e-3
    header = (out / "trace.csv").read_text().splitlines()[0].split(",")
    for column in ("t", "com_x", "com_vx", "cp_x", "zmp_des_x", "zmp_x", "left_yaw", "right_x", "phase"):
        assert column in header
    assert (out / "xy.png").stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "paper_b" in printed and "goal error" in printed


def test_bad_setting_exits_2_with_one_line(capsys):
    """An unknown stack exits with code 2 and one line naming the valid stacks."""
    code = main(["run", "paper_a", "--set", "locomotion.kind=herdt", "--no-plots"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1
    assert "herdt" in err and "rail-zmp" in err


def test_list_names_stages_robots_and_scenarios(capsys):
    """`workbench list` shows the registered stages, robots and scenario files."""
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("rail-zmp", "virtual-rail", "zmp-stepping", "lipm", "mighty", "paper_a", "paper_c"):
        assert name in out


def test_list_gives_each_profile_its_summary(capsys):
    """`workbench list` gives each bundled profile the first line of its comment; the docs explain each."""
    from workbench.config import profile_summary
    from workbench.paths import PACKAGE_DIR, profile_files

    assert main(["list"]) == 0
    out = capsys.readouterr().out.splitlines()
    docs = (PACKAGE_DIR.parent / "docs" / "design" / "profiles.md").read_text()
    for path in profile_files():
        summary = profile_summary(path)
        assert len(summary) > 20, path.name  # a sentence, not a stray comment
        assert any(line.split() and line.split()[0] == path.stem and summary in line for line in out)
        assert f"## {path.stem}\n" in docs, f"docs/design/profiles.md has no section on {path.stem}"


@pytest.mark.parametrize("args", [["run", "paper_a", "--set", "plant.kind=lipm", "--no-plots", "--json"]])
def test_console_script_output_is_clean(tmp_path, args):
    """The installed console script prints only its own output (no C++ library noise)."""
    proc = subprocess.run(
        [sys.executable, "-m", "workbench.cli", *args, "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        check=True,
    )
    assert proc.stderr == ""
    json.loads(proc.stdout)


@pytest.mark.parametrize(
    ("sets", "names"),
    [
        (["locomotion.kind=preview", "plant.dt=0.002"], ("preview_period", "plant.dt")),
        (["locomotion.kind=rail-zmp-adaptive", "locomotion.region_yaw=[0.1, 0.2]"], ("region_yaw",)),
        (["locomotion.kind=herdt-mpc", "locomotion.sampling_period=1e-9"], ("locomotion.sampling_period",)),
    ],
)
def test_a_stage_refusing_its_parameters_exits_2_with_one_line(capsys, tmp_path, sets, names):
    """An error raised while a stage is built is the one-line exit-2 error of a bad key, no traceback."""
    args = ["run", "paper_a", "--set", "plant.kind=lipm", "--no-plots", "--out", str(tmp_path / "o")]
    for assignment in sets:
        args += ["--set", assignment]
    code = main(args)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("workbench: error: locomotion")
    assert all(name in err for name in names), err
    assert "Traceback" not in err


def test_console_script_refusal_has_no_traceback(tmp_path):
    """The installed entry point prints the refusal of a stage as one line on stderr (exit 2)."""
    proc = subprocess.run(
        [sys.executable, "-m", "workbench.cli", "run", "paper_a", "--set", "plant.kind=lipm",
         "--set", "locomotion.kind=preview", "--set", "plant.dt=0.002", "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stdout == "" and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
