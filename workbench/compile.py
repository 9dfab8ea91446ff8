"""``workbench compile``: the control cycle's hot modules compiled with mypyc, in place, or removed again.

The modules of :data:`MODULES` are those a cycle spends its Python time in: the per-cycle
types, the swing foot, the geometry, the footstep stage, the stage bases, the two worlds, the
stepping lifecycle, the ``zmp-stepping`` law, the stabilizer, the PlaCo IK, the plants'
reading, the LIPM stepper, and ``herdt-mpc``'s stage, reference, QP build and prediction.
They type-check under mypy, and mypyc compiles them into one shared library
(``controllers/cycle__mypyc``) with an extension module beside each source, which Python then
imports in its place. The traces are those of the sources, bit for bit
(``tests/workbench/test_compile.py``; ``docs/design/speed.md`` gives the figures). The build
records its sources' hashes; :mod:`controllers.compiled` runs the sources again, with one
line on stderr, once one of them changes.

Needs the ``compiled`` extra (mypy, setuptools) and a C compiler.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from controllers import compiled
from workbench.errors import RunError

MODULES = (
    "controllers.types",
    "controllers.swing",
    "controllers.geometry",
    "controllers.com.frames",
    "controllers.footstep.virtual_rail",
    "controllers.base",
    "controllers.stepping",
    "controllers.com.zmp_stepping",
    "controllers.stabilizer.base",
    "controllers.stabilizer.kinds",
    "controllers.stabilizer.momentum",
    "controllers.stabilizer.damping",
    "controllers.ik.common",
    "controllers.ik.placo_ik",
    "controllers.lipm",
    "controllers.mpc.prediction",
    "controllers.mpc.herdt.buffers",
    "controllers.mpc.herdt.reference",
    "controllers.mpc.herdt.problem",
    "controllers.mpc.herdt.stage",
    "workbench.plants.base",
    "workbench.plants.pybullet_plant",
    "workbench.plants.mujoco_plant",
)
GROUP = "controllers.cycle"  # the shared library: controllers/cycle__mypyc.<suffix>
LOG = "compile.log"

_SETUP = """
import sys
from setuptools import setup
from mypyc.build import mypycify
files = sys.argv[1:]
sys.argv = [sys.argv[0], "build_ext", "--inplace", "--build-temp", {temp!r}]
setup(
    name="workbench-compiled-cycle",
    ext_modules=mypycify(
        ["--ignore-missing-imports", "--follow-imports=silent", *files],
        opt_level="3", group_name={group!r}, target_dir={temp!r},
    ),
)
"""


def _source(module: str, root: Path) -> Path:
    return root / (module.replace(".", "/") + ".py")


def clean(root: Path = compiled.ROOT) -> list[Path]:
    """Remove the build: every extension module beside a source, the shared library, the manifest.

    Returns:
        The files removed.
    """
    suffix = compiled.python_tag()
    removed = [source.with_name(source.stem + suffix) for source in compiled.extension_modules(root).values()]
    removed += [
        path
        for path in (root / (GROUP.replace(".", "/") + "__mypyc" + suffix), compiled.manifest_path(root))
        if path.exists()
    ]
    for path in removed:
        path.unlink()
    return removed


def build(root: Path = compiled.ROOT, log_dir: Path | None = None) -> tuple[float, Path]:
    """Compile :data:`MODULES` in place and write the manifest; ``(seconds, log file)``.

    Raises:
        RunError: mypy (mypyc) or setuptools is missing, or the build failed (the log says why).
    """
    try:
        import mypyc.build  # noqa: F401
        import setuptools  # noqa: F401
    except ImportError:
        raise RunError("workbench compile needs mypyc and setuptools: pip install -e '.[compiled]'") from None
    clean(root)
    log_dir = log_dir or root / "build"
    log_dir.mkdir(parents=True, exist_ok=True)
    log = log_dir / LOG
    files = [str(_source(m, root).relative_to(root)) for m in MODULES]
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="workbench-compile-") as temp, log.open("w") as out:
        script = _SETUP.format(temp=temp, group=GROUP)
        done = subprocess.run(
            [sys.executable, "-c", script, *files],
            cwd=root,
            stdout=out,
            stderr=subprocess.STDOUT,
            check=False,
        )
    if done.returncode != 0:
        clean(root)
        raise RunError(f"workbench compile: the build failed (exit {done.returncode}); see {log}")
    manifest = {
        "python": compiled.python_tag(),
        "group": GROUP,
        "sources": {m: compiled.source_hash(_source(m, root)) for m in MODULES},
    }
    compiled.manifest_path(root).write_text(json.dumps(manifest, indent=2) + "\n")
    return time.perf_counter() - start, log


def loaded_from(modules: tuple[str, ...] = MODULES) -> dict[str, str]:
    """Module -> ``compiled``, ``source`` or ``unavailable`` (an optional dependency is missing), as a
    fresh interpreter imports them (a subprocess)."""
    code = (
        "import importlib, json, sys\n"
        "out = {}\n"
        "for m in sys.argv[1:]:\n"
        "    try:\n"
        "        f = importlib.import_module(m).__file__\n"
        "    except ImportError:\n"
        "        out[m] = 'unavailable'\n"
        "        continue\n"
        "    out[m] = 'compiled' if f.endswith(('.so', '.pyd')) else 'source'\n"
        "print(json.dumps(out))\n"
    )
    done = subprocess.run(
        [sys.executable, "-W", "ignore", "-c", code, *modules], capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        raise RunError(
            f"workbench compile: importing the modules failed: {done.stderr.strip().splitlines()[-1]}"
        )
    return json.loads(done.stdout)
