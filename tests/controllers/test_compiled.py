"""Tests of the guard that keeps a stale compiled cycle from running (controllers/compiled.py)."""

import json
import subprocess
import sys

import pytest

from controllers import compiled

SUFFIX = compiled.python_tag()


def _tree(tmp_path, sources=("controllers/a.py", "workbench/plants/b.py"), compiled_ones=None, manifest=True):
    """A fake tree: sources, extension modules beside some, and a manifest of their hashes."""
    for source in sources:
        path = tmp_path / source
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"X = {source!r}\n")
    names = {}
    for source in sources if compiled_ones is None else compiled_ones:
        path = tmp_path / source
        path.with_name(path.stem + SUFFIX).write_bytes(b"\0")
        names[".".join(path.relative_to(tmp_path).with_suffix("").parts)] = compiled.source_hash(path)
    if manifest:
        (tmp_path / "controllers" / compiled.MANIFEST.name).write_text(
            json.dumps({"python": SUFFIX, "sources": names})
        )
    return tmp_path


def test_a_tree_never_compiled_is_left_alone(tmp_path):
    """No extension module: nothing to guard, whatever the environment says."""
    root = _tree(tmp_path, compiled_ones=(), manifest=False)
    assert compiled.check(root, {}) == ("absent", {})
    assert compiled.check(root, {compiled.INTERPRETED: "1"}) == ("absent", {})


def test_a_build_that_matches_its_sources_runs_compiled(tmp_path):
    """Every compiled source unchanged since the build: the extension modules are imported."""
    assert compiled.check(_tree(tmp_path), {}) == ("compiled", {})


def test_a_changed_source_sends_every_module_back_to_its_source(tmp_path):
    """One edited source: all compiled modules run from source (they call each other natively)."""
    root = _tree(tmp_path)
    (root / "workbench/plants/b.py").write_text("X = 'edited'\n")
    state, sources = compiled.check(root, {})
    assert state == "workbench/plants/b.py changed after it was compiled"
    assert sources == {
        "controllers.a": root / "controllers/a.py",
        "workbench.plants.b": root / "workbench/plants/b.py",
    }


@pytest.mark.parametrize(
    ("change", "why"),
    [
        ("no manifest", "have no manifest"),
        ("other python", "for another Python"),
        ("unrecorded", "controllers.c is compiled but not in the manifest"),
        ("removed extension", "controllers.a is in the manifest but not compiled"),
    ],
)
def test_a_build_out_of_step_with_its_manifest_is_stale(tmp_path, change, why):
    """A missing or foreign manifest, or extension modules it does not list, mean the sources run."""
    root = _tree(tmp_path, manifest=change != "no manifest")
    manifest = root / "controllers" / compiled.MANIFEST.name
    if change == "other python":
        manifest.write_text(json.dumps({"python": ".cpython-39-x.so", "sources": {}}))
    elif change == "unrecorded":
        (root / "controllers/c.py").write_text("X = 1\n")
        (root / f"controllers/c{SUFFIX}").write_bytes(b"\0")
    elif change == "removed extension":
        (root / f"controllers/a{SUFFIX}").unlink()
    state, sources = compiled.check(root, {})
    assert why in state and sources


def test_the_environment_asks_for_the_sources(tmp_path):
    """WORKBENCH_INTERPRETED set: every compiled module runs from its source; "0" or "" does not."""
    root = _tree(tmp_path)
    state, sources = compiled.check(root, {compiled.INTERPRETED: "1"})
    assert state == "interpreted" and set(sources) == {"controllers.a", "workbench.plants.b"}
    for off in ("", "0"):
        assert compiled.check(root, {compiled.INTERPRETED: off})[0] == "compiled"


def test_the_finder_imports_the_listed_modules_from_their_sources(tmp_path):
    """In a fresh interpreter the guard's finder wins over an extension module that is not loadable."""
    root = _tree(tmp_path)
    (root / "controllers/__init__.py").write_text("")
    # the guard module comes from the real tree, the package from tmp_path
    guard = str(compiled.__file__)
    code = (
        f"import importlib.util, sys; spec = importlib.util.spec_from_file_location('g', {guard!r})\n"
        "g = importlib.util.module_from_spec(spec); spec.loader.exec_module(g)\n"
        "sys.path.insert(0, sys.argv[1]); from pathlib import Path\n"
        "sys.meta_path.insert(0, g._Sources({'controllers.a': Path(sys.argv[1]) / 'controllers/a.py'}))\n"
        "import controllers.a; print(controllers.a.X, controllers.a.__file__.endswith('a.py'))\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(root)], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["controllers/a.py", "True"]
