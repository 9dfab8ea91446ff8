"""Whether the control cycle runs compiled, and the guard that keeps a stale build from running.

``workbench compile`` compiles the cycle's hot modules with mypyc, in place: each gets an
extension module beside its source, which Python imports in its place, and the build writes
a manifest of the sources it compiled, with their hashes (:data:`MANIFEST`). Importing this
package checks that manifest before any compiled module loads. When a source changed since
the build, the build was made for another Python, or an extension module has no manifest,
every compiled module is imported from its source instead, with one line on stderr; setting
:data:`INTERPRETED` in the environment does the same, silently. An installed package without
a build, or a tree that was never compiled, is left alone.
"""

from __future__ import annotations

import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import json
import os
import sys
from collections.abc import Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent  # the tree holding controllers/ and workbench/
MANIFEST = ROOT / "controllers" / "compiled-cycle.json"
INTERPRETED = "WORKBENCH_INTERPRETED"  # set (to anything but "" or "0"): run the sources
PACKAGES = ("controllers", "workbench")
_EXTENSION = importlib.machinery.EXTENSION_SUFFIXES[0]  # e.g. .cpython-311-x86_64-linux-gnu.so


def source_hash(path: Path) -> str:
    """The SHA-256 of a source file, as the manifest records it."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def python_tag() -> str:
    """The Python an extension module is built for (its suffix)."""
    return _EXTENSION


def manifest_path(root: Path = ROOT) -> Path:
    """Where the build of the tree at ``root`` records its sources."""
    return root / MANIFEST.relative_to(ROOT)


def extension_modules(root: Path = ROOT) -> dict[str, Path]:
    """Module name -> source path of every extension module beside a source, under the packages."""
    found = {}
    for package in PACKAGES:
        for ext in sorted((root / package).rglob(f"*{_EXTENSION}")):
            source = ext.with_name(ext.name[: -len(_EXTENSION)] + ".py")
            if source.is_file():
                found[".".join(source.relative_to(root).with_suffix("").parts)] = source
    return found


def check(root: Path = ROOT, environ: Mapping[str, str] = os.environ) -> tuple[str, dict[str, Path]]:
    """What the import system should do: ``(state, sources)``.

    ``state`` is ``absent`` (nothing compiled), ``compiled`` (the build matches its sources),
    ``interpreted`` (:data:`INTERPRETED` is set) or a sentence saying why the build is stale;
    ``sources`` maps each module to import from its source instead (empty when compiled).
    """
    extensions = extension_modules(root)
    if not extensions:
        return "absent", {}
    if environ.get(INTERPRETED, "") not in ("", "0"):
        return "interpreted", extensions
    try:
        manifest = json.loads(manifest_path(root).read_text())
        recorded = manifest["sources"]
    except (OSError, ValueError, KeyError, TypeError):
        return f"the compiled modules have no manifest ({MANIFEST.name})", extensions
    if manifest.get("python") != python_tag():
        return f"the build is for another Python ({manifest.get('python')})", extensions
    unrecorded = sorted(set(extensions) - set(recorded))
    if unrecorded:
        return f"{unrecorded[0]} is compiled but not in the manifest", extensions
    for module, digest in recorded.items():
        source = root / (module.replace(".", "/") + ".py")
        if module not in extensions:
            return f"{module} is in the manifest but not compiled", extensions
        if not source.is_file() or source_hash(source) != digest:
            return f"{source.relative_to(root)} changed after it was compiled", extensions
    return "compiled", {}


class _Sources(importlib.abc.MetaPathFinder):
    """Imports the listed modules from their sources, ahead of their extension modules."""

    def __init__(self, sources: Mapping[str, Path]) -> None:
        self.sources = dict(sources)

    def find_spec(self, name, path=None, target=None):  # noqa: ANN001 - the finder protocol
        source = self.sources.get(name)
        return None if source is None else importlib.util.spec_from_file_location(name, source)


def install() -> str:
    """Put the sources ahead of a stale build (once per process); the state found (:func:`check`)."""
    for finder in sys.meta_path:
        if isinstance(finder, _Sources):
            return "interpreted"
    state, sources = check()
    if sources:
        sys.meta_path.insert(0, _Sources(sources))
        if state != "interpreted":  # one line, once per process
            print(
                f"workbench: the compiled control cycle is stale ({state}): running the Python sources; "
                "`workbench compile` rebuilds it, `workbench compile --clean` removes it",
                file=sys.stderr,
            )
    return state


STATE = install()
"""What :func:`install` found when this package was first imported."""
