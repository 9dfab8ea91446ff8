"""Tests of a results folder's run simulated again (``workbench run --results DIR --run-id ID``)."""

import json

import pytest

from tests.workbench.suites.conftest import write_suite
from workbench.cli import main
from workbench.errors import ConfigError
from workbench.suites.replay import find_run
from workbench.suites.results import ResultsWriter, read_rows


@pytest.fixture
def benched(tmp_path):
    """A two-run suite benched on lipm with a ``--set`` (recorded in the session): its folder and rows."""
    path = write_suite(tmp_path, extra='executor = "in-process"', grid='"goals.seed" = [1, 2]')
    out = tmp_path / "out"
    argv = ["bench", str(path), "--out", str(out), "--set", "scenario.duration=1.5", "--no-progress"]
    assert main(argv) == 0
    return out, read_rows(out)


def _run_json(capsys, *argv):
    capsys.readouterr()
    assert main(["run", *argv, "--json", "--no-plots"]) == 0
    text = capsys.readouterr().out
    return text, json.loads(text[text.index("{") :])


def test_a_run_of_a_results_folder_is_simulated_again_to_the_same_outcome(benched, capsys, tmp_path):
    """A prefix of a row's id rebuilds that run, the bench's --set included: the same outcome and figures."""
    out, rows = benched
    for row in rows:
        text, summary = _run_json(capsys, "--results", str(out), "--run-id", row["run_id"][:6],
                                  "--out", str(tmp_path / row["run_id"]))  # fmt: skip
        assert f"run {row['run_id']} of suite tiny" in text
        assert summary["sim_time_s"] == pytest.approx(1.5)  # the bench's --set
        for key in ("outcome", "steps", "goal_error_m", "goal_error_deg", "touchdown_cp_error_max_m"):
            assert summary[key] == row[key], key


def test_set_applies_on_top_of_the_rebuilt_run(benched, capsys, tmp_path):
    """--set changes the rebuilt run (here its duration), the rest as benched."""
    out, rows = benched
    _, summary = _run_json(capsys, "--results", str(out), "--run-id", rows[0]["run_id"],
                           "--set", "scenario.duration=0.4", "--out", str(tmp_path / "short"))  # fmt: skip
    assert summary["sim_time_s"] == pytest.approx(0.4) and summary["steps"] < rows[0]["steps"]


def test_bad_run_ids_and_option_mixes_are_one_line_errors(benched, capsys, tmp_path):
    """An unknown, empty or ambiguous id, a run the suite no longer has, or a bad mix of options."""
    out, rows = benched
    with pytest.raises(ConfigError, match=r"run id 'nope': no run of .* has it \(2 rows"):
        find_run(out, "nope")
    with pytest.raises(ConfigError, match="empty"):
        find_run(out, "")
    with ResultsWriter(out) as writer:  # a row of a run the suite file no longer expands to
        writer.append({**rows[0], "run_id": rows[0]["run_id"][:4] + "-stale"})
    with pytest.raises(ConfigError, match=rf"run id '{rows[0]['run_id'][:4]}': 2 runs of .* start with it"):
        find_run(out, rows[0]["run_id"][:4])
    with pytest.raises(ConfigError, match="no longer expands to it"):
        find_run(out, rows[0]["run_id"][:4] + "-stale")
    with pytest.raises(ConfigError, match="no results.csv here"):
        find_run(tmp_path, "x")
    for argv, message in (
        (["--results", str(out)], "go together"),
        (["paper_a", "--results", str(out), "--run-id", rows[0]["run_id"]], "not both"),
    ):
        capsys.readouterr()
        assert main(["run", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0]
