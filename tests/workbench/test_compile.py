"""Tests of `workbench compile`: the compiled cycle gives the sources' traces; clean, status and errors."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from controllers import compiled
from workbench import compile as build
from workbench.cli import main

# (scenario, plant, duration [s], overrides): rail-zmp on both plants, herdt-mpc re-planning every 10 ms
RUNS = (
    ("paper_a", "lipm", 4.0, []),
    ("paper_c", "pybullet", 2.0, []),
    ("paper_b", "lipm", 3.0, ["locomotion.kind=herdt-mpc", "locomotion.replan_period=0.01"]),
)
_TRACE = """
import json, sys
from workbench.config import load_config
from workbench.loop import simulate
from workbench.paths import resolve_config
out = {}
for scenario, plant, duration, extra in json.loads(sys.argv[1]):
    overrides = [f"plant.kind={plant}", f"scenario.duration={duration}", *extra]
    config = load_config(resolve_config(scenario), overrides)
    out[f"{scenario}-{plant}-{len(extra)}"] = simulate(config).trace.tolist()
print(json.dumps(out))
"""


def _traces(interpreted: bool) -> dict[str, np.ndarray]:
    env = {k: v for k, v in os.environ.items() if k != compiled.INTERPRETED}
    if interpreted:
        env[compiled.INTERPRETED] = "1"
    done = subprocess.run(
        [sys.executable, "-c", _TRACE, json.dumps(RUNS)], capture_output=True, text=True, env=env, check=True
    )
    return {k: np.array(v, dtype=float) for k, v in json.loads(done.stdout.splitlines()[-1]).items()}


@pytest.mark.skipif(
    compiled.STATE != "compiled", reason="the cycle is not compiled (run `workbench compile`)"
)
def test_the_compiled_cycle_gives_the_traces_of_the_sources():
    """Compiled and interpreted, rail-zmp (lipm, pybullet) and herdt-mpc (lipm): equal traces, bit for bit."""
    assert all(how == "compiled" for how in build.loaded_from().values() if how != "unavailable")
    assert build.loaded_from(("controllers.stepping",)) == {"controllers.stepping": "compiled"}
    fast, slow = _traces(interpreted=False), _traces(interpreted=True)
    assert set(fast) == set(slow) == {f"{s}-{p}-{len(extra)}" for s, p, _, extra in RUNS}
    for key in fast:
        assert fast[key].shape == slow[key].shape and len(fast[key]) > 1000
        np.testing.assert_array_equal(fast[key], slow[key], err_msg=key)


def test_interpreted_on_request_loads_every_module_from_its_source():
    """WORKBENCH_INTERPRETED=1: the hot modules come from their sources, compiled tree or not."""
    code = (
        "import json, importlib, sys\n"
        "print(json.dumps({m: importlib.import_module(m).__file__.endswith('.py') for m in sys.argv[1:]}))\n"
    )
    env = {**os.environ, compiled.INTERPRETED: "1"}
    done = subprocess.run(
        [sys.executable, "-c", code, "controllers.stepping", "workbench.plants.pybullet_plant"],
        capture_output=True, text=True, env=env, check=True,
    )  # fmt: skip
    assert all(json.loads(done.stdout).values())


def test_clean_of_a_tree_without_a_build_removes_nothing(tmp_path):
    """`clean` on a tree that was never compiled finds nothing to remove."""
    (tmp_path / "controllers").mkdir()
    (tmp_path / "controllers" / "a.py").write_text("")
    assert build.clean(tmp_path) == []
    assert (tmp_path / "controllers" / "a.py").exists()


def test_clean_removes_the_extension_modules_and_the_manifest(tmp_path):
    """The build's files (a module's extension, the shared library, the manifest) go; the sources stay."""
    suffix = compiled.python_tag()
    (tmp_path / "controllers").mkdir()
    for name in ("swing.py", f"swing{suffix}", f"cycle__mypyc{suffix}", compiled.MANIFEST.name):
        (tmp_path / "controllers" / name).write_text("")
    removed = {p.name for p in build.clean(tmp_path)}
    assert removed == {f"swing{suffix}", f"cycle__mypyc{suffix}", compiled.MANIFEST.name}
    assert [p.name for p in (tmp_path / "controllers").iterdir()] == ["swing.py"]


def test_compile_without_mypyc_is_a_one_line_error(monkeypatch, capsys):
    """No mypyc installed: `workbench compile` exits 1 with one line naming the extra to install."""
    monkeypatch.setitem(sys.modules, "mypyc.build", None)
    assert main(["compile"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install -e '.[compiled]'" in err[0]


def test_status_says_how_the_cycle_runs(capsys):
    """`workbench compile --status` prints the guard's state, and each module's origin once compiled."""
    assert main(["compile", "--status"]) == 0
    out = capsys.readouterr().out
    state, _ = compiled.check()
    assert f"compiled cycle: {state}" in out
    if state != "absent":
        assert "controllers.stepping" in out
