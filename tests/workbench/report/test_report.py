"""Tests of `workbench report` on small real results folders."""

import re

import pytest

from tests.workbench.suites.conftest import write_suite
from workbench.cli import main
from workbench.errors import ConfigError
from workbench.report.build import build_report
from workbench.report.tables import shifted_geometric_mean
from workbench.suites.executors import InProcess
from workbench.suites.runner import run_suite
from workbench.suites.suite import expand, load_suite

GOAL_GRID = (
    '"scenario.goals[1]" = { turn = { x = 0.1, y = -0.05, yaw = -30.0 },'
    " side = { x = 0.1, y = 0.05, yaw = 0.0 } }\n"
    '"scenario.goals[1].t" = { from = 0.3, to = 0.5, step = 0.1 }'
)
PUSH_GRID = '"push.direction" = [0.0, 90.0]\n"push.t" = [0.3]\n"push.magnitude" = [0.2, 3.0]'


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A results folder with a goal-change-like suite (traces, timing) and a push suite."""
    tmp = tmp_path_factory.mktemp("report")
    out = tmp / "out"
    change = write_suite(
        tmp,
        "change",
        grid=GOAL_GRID,
        extra='traces = ["tiny"]\ntiming_samples = true\nmetrics = ["responsiveness"]',
        report='metrics = ["steps", "goal_error_m", "cycle_median_us"]\n'
        'success_map = { x = "scenario.goals[1].t", y = "scenario.goals[1]" }\n'
        'xy_scenario = "tiny"\ntiming = true\nresponsiveness = true',
    )
    push = write_suite(
        tmp,
        "pushes",
        grid=PUSH_GRID,
        success="survived",
        extra='metrics = ["push"]',
        report='push_envelope = { magnitude = "push.magnitude", direction = "push.direction" }',
    )
    for path in (change, push):
        run_suite(expand(load_suite(path)), out, InProcess())
    return out


def test_report_has_every_table_and_plot(results, tmp_path):
    """Markdown and HTML carry the header, the titled tables and the figures of each suite."""
    files = build_report(results, tmp_path / "rep")
    md = files["markdown"].read_text()
    for title in (
        "environment of the last bench invocation",
        "numpy",
        "pybullet",
        "suites: runs planned",
        "change: success rate per stack",
        "change: steps taken [-], shifted geometric mean",
        "change: per second goal",
        "change: compute per cycle per stage [us]",
        "change: compute per cycle relative to rail-zmp",
        "change: reaction delay to a goal change",
        "pushes: largest impulse survived at every phase",
        "Known limitations",
    ):
        assert title in md, title
    images = re.findall(r"!\[[^]]*\]\(([^)]+)\)", md)
    kinds = {name.split("-")[0] for name in images}
    assert {"xy", "zmp", "success", "timing", "delays", "push"} <= kinds
    assert all((tmp_path / "rep" / name).stat().st_size > 1000 for name in images)
    html = files["html"].read_text()
    assert html.count("data:image/png;base64,") == len(images) and "<table>" in html


def test_push_envelope_is_the_largest_survived_impulse(results, tmp_path):
    """0.2 N s is survived and 3 N s is not, so the envelope is 0.2 in both directions."""
    md = build_report(results, tmp_path / "rep")["markdown"].read_text()
    block = md.split("pushes: largest impulse survived at every phase")[1]
    row = next(line for line in block.splitlines() if line.startswith("| rail-zmp"))
    assert row.split("|")[3:5] == [" 0.2 ", " 0.2 "]


def test_shifted_geometric_mean():
    """The shifted geometric mean of equal values is the value; a zero does not dominate."""
    assert shifted_geometric_mean([2.0, 2.0], 1.0) == pytest.approx(2.0)
    assert shifted_geometric_mean([0.0, 3.0], 1.0) == pytest.approx(1.0)


def test_report_of_a_folder_without_results_is_an_error(tmp_path, capsys):
    """A folder without results.csv is a ConfigError (exit code 2 from the CLI)."""
    with pytest.raises(ConfigError, match="no results.csv"):
        build_report(tmp_path)
    assert main(["report", str(tmp_path)]) == 2


def test_suite_sweeping_the_ik_compares_the_ik_stages():
    """Rows of two IKs get stack labels `stack + ik`; the ratios are taken to placo's."""
    from workbench.report.data import SuiteData, label_iks
    from workbench.report.tables import timing_ratio_table

    def row(ik, ik_us):
        timing = {stage: {"median": ik_us if stage == "ik" else 10.0, "p99": 20.0, "max": 30.0}
                  for stage in ("locomotion", "ik", "plant", "cycle")}  # fmt: skip
        return {"stack": "rail-zmp", "plant": "pybullet", "ik": ik, "timing_us": timing}

    rows = label_iks([row("placo", 20.0), row("lm", 120.0)])
    assert [r["stack"] for r in rows] == ["rail-zmp + placo", "rail-zmp + lm"]
    assert label_iks([row("placo", 20.0)])[0]["stack"] == "rail-zmp"
    # one IK per plant (the plants' defaults): no labels
    lipm = {**row("none", 0.1), "plant": "lipm"}
    assert [r["stack"] for r in label_iks([row("placo", 20.0), lipm])] == ["rail-zmp", "rail-zmp"]
    table = timing_ratio_table(SuiteData("ik-timing", {}, tuple(rows)))
    ik_median = table.headers.index("ik median")
    assert [r[ik_median] for r in table.rows] == ["1.00", "6.00"]


def test_report_hint_naming_a_path_that_is_not_a_grid_axis_is_a_clear_error():
    """A success_map over a key the suite does not sweep: one line naming it and the axes."""
    from workbench.report.build import _check_grid_paths
    from workbench.report.data import SuiteData

    suite = SuiteData("s", {}, ({"params": {"ik.kind": "lm"}}, {"params": {"ik.kind": "placo"}}))
    _check_grid_paths(suite, "success_map", "ik.kind")
    with pytest.raises(ConfigError, match=r"'scenario', not a grid path.*grid paths: ik.kind"):
        _check_grid_paths(suite, "success_map", "scenario", "ik.kind")


def test_cross_plant_agreement_counts_same_outcomes_and_who_fell():
    """Two plants on the same grid points: the share of equal outcomes and the falls on one plant only."""
    from workbench.report.data import SuiteData
    from workbench.report.tables import cross_plant_table

    def row(plant, level, outcome):
        return {"stack": "rail-zmp", "plant": plant, "scenario": "s", "params": {"g": level}, "seed": 0,
                "outcome": outcome}  # fmt: skip

    rows = (
        row("pybullet", "a", "reached"), row("mujoco", "a", "reached"),
        row("pybullet", "b", "fell"), row("mujoco", "b", "reached"),
        row("pybullet", "c", "reached"), row("mujoco", "c", "fell"),
        row("pybullet", "d", "walked"), row("mujoco", "d", "reached"),
        row("lipm", "a", "reached"),
    )  # fmt: skip
    table = cross_plant_table(SuiteData("t", {}, rows))
    assert table.rows == (("rail-zmp", "mujoco / pybullet", "4", "25.0%", "1", "1"),)
    assert cross_plant_table(SuiteData("t", {}, rows[:1] + rows[-1:])) is None


def test_paired_table_and_findings_compare_each_stack_with_the_baseline_point_by_point():
    """A stack that wins 12 of 12 differing points is 'better' after Holm, with intervals in the findings."""
    from workbench.report.data import SuiteData
    from workbench.report.tables import findings, paired_table, success_table

    def row(stack, level, ok):
        outcome = "reached" if ok else "fell"
        return {"stack": stack, "plant": "pybullet", "robot": "mighty", "scenario": "s",
                "params": {"g": level}, "seed": 0, "success": ok, "outcome": outcome}  # fmt: skip

    rows = tuple(row("rail-zmp", i, i >= 12) for i in range(20))
    rows += tuple(row("other", i, True) for i in range(20))
    rows += tuple(row("same", i, i >= 12) for i in range(20))
    suite = SuiteData("t", {}, rows)
    table = paired_table(suite)
    assert table.rows[0][:6] == ("other", "pybullet", "20", "20 / 8", "12", "0")
    assert table.rows[0][-1] == "better" and table.rows[1][-1] == "not significant"
    assert float(table.rows[0][7]) == pytest.approx(2 * 2 * 0.5**12, rel=0.01)  # Holm over 2 comparisons
    assert "83.9-100.0%" in success_table(suite).rows[1]  # Wilson, 20 of 20
    sentence = next(f for f in findings(suite) if f.startswith("On pybullet, other"))
    assert "20/20 (83.9-100.0%)" in sentence and "better" in sentence
    assert any("same outcome on each of the 20 points" in f for f in findings(suite))


def test_every_file_the_html_report_references_exists(tmp_path):
    """The HTML page: PNGs embedded, every src/href that is not a data URI names a file beside the page."""

    from workbench.report.render import Figure, Heading, to_html

    png = tmp_path / "a.png"
    png.write_bytes(b"\\x89PNG\\r\\n\\x1a\\n")
    anim = tmp_path / "anim" / "walk.webp"
    anim.parent.mkdir()
    anim.write_bytes(b"RIFF0000WEBP")
    page = tmp_path / "report.html"
    page.write_text(to_html([Heading("h"), Figure("still", png), Figure("moving", anim)], "t", tmp_path))
    refs = referenced_files(page)
    assert refs == ["anim/walk.webp"]
    assert all((page.parent / ref).exists() for ref in refs)


def referenced_files(page):
    """The src and href values of an HTML page that are files (not data URIs, anchors or URLs)."""
    from html.parser import HTMLParser

    class Refs(HTMLParser):
        def __init__(self):
            super().__init__()
            self.refs = []

        def handle_starttag(self, tag, attrs):
            for name, value in attrs:
                if name in ("src", "href") and value and not value.startswith(("data:", "#", "http")):
                    self.refs.append(value)

    parser = Refs()
    parser.feed(page.read_text())
    return parser.refs


def test_every_committed_report_references_only_existing_files():
    """Each results/*/report/report.html names only files that are committed beside it."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[3] / "results"
    pages = sorted(root.glob("*/report/report.html")) if root.is_dir() else []
    if not pages:
        pytest.skip("no committed reports in this checkout")
    for page in pages:
        for ref in referenced_files(page):
            assert (page.parent / ref).exists(), (page, ref)


def test_push_envelope_by_a_grid_path_gives_one_envelope_per_value():
    """push_envelope(by=...): each stabilizer kind its own envelope, labelled with its value."""
    from workbench.report.data import SuiteData
    from workbench.report.tables import push_envelope

    def row(kind, direction, magnitude, survived):
        params = {"stabilizer.kind": kind, "push.direction": direction, "push.magnitude": magnitude}
        return {"stack": "rail-zmp", "plant": "pybullet", "params": params, "success": survived}

    rows = (
        row("blend", 0.0, 0.4, True), row("blend", 0.0, 0.8, True), row("blend", 0.0, 1.2, False),
        row("dcm", 0.0, 0.4, True), row("dcm", 0.0, 0.8, False), row("dcm", 0.0, 1.2, True),
    )  # fmt: skip
    suite = SuiteData("kinds", {}, rows)
    assert push_envelope(suite, "push.magnitude", "push.direction", None, "stabilizer.kind") == {
        ("rail-zmp, kind = blend", "pybullet"): {0.0: 0.8},
        ("rail-zmp, kind = dcm", "pybullet"): {0.0: 0.4},  # 1.2 survived, but not every smaller one
    }
    assert push_envelope(suite, "push.magnitude", "push.direction", None) == {
        ("rail-zmp", "pybullet"): {0.0: 0.4}
    }
