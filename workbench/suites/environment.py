"""The machine and software a benchmark ran on, for the report's header."""

from __future__ import annotations

import os
import platform
import socket
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any

from controllers import compiled
from workbench import __version__

LIBRARIES = (
    "numpy", "scipy", "placo", "pybullet", "mujoco", "qpsolvers", "osqp", "daqp", "casadi", "dask",
    "distributed",
)  # fmt: skip
NOT_INSTALLED = "not installed"


def cpu_model() -> str:
    """The CPU model name (from /proc/cpuinfo on Linux), else what ``platform`` says."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def library_versions(names: tuple[str, ...] = LIBRARIES) -> dict[str, str]:
    """Installed version of each library, or ``"not installed"``."""
    versions = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = NOT_INSTALLED
    return versions


def source_commit() -> str:
    """The git commit of the source tree (``+``: with uncommitted changes), else ``unknown``."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        if head.returncode != 0:
            return "unknown"
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=10,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head.stdout.strip() + ("+" if dirty.stdout.strip() else "")


def blas() -> str:
    """numpy's BLAS and the kernels it chose for this CPU (``OPENBLAS_CORETYPE`` when set).

    Outcomes at marginal points depend on the kernels (README, limitations): runs compared
    point by point across machines should use the same ones.
    """
    try:
        import numpy  # noqa: F401  (threadpoolctl reports the libraries loaded)
        from threadpoolctl import threadpool_info
    except ImportError:
        return "unknown (threadpoolctl not installed)"
    libraries = [
        i for i in threadpool_info() if i.get("user_api") == "blas" and "numpy" in i.get("filepath", "")
    ]
    if not libraries:
        return "unknown"
    info = libraries[0]
    text = f"{info.get('internal_api')} {info.get('version')}, {info.get('architecture')} kernels"
    forced = os.environ.get("OPENBLAS_CORETYPE")
    return text + (f" (OPENBLAS_CORETYPE={forced})" if forced else "")


def environment() -> dict[str, Any]:
    """Workbench version and commit, date, host, CPU, BLAS kernels, load, Python, library versions and
    whether the control cycle runs compiled."""
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = []
    return {
        "workbench": __version__,
        "commit": source_commit(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %z"),
        "host": socket.gethostname(),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "blas": blas(),
        "load_average": load,
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "libraries": library_versions(),
        "control_cycle": compiled.STATE,  # compiled (workbench compile), interpreted, absent or why stale
    }
