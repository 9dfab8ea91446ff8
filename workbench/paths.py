"""Where the bundled benchmark files live."""

from __future__ import annotations

from pathlib import Path

from workbench.errors import ConfigError

PACKAGE_DIR = Path(__file__).resolve().parent


def benchmarks_dir() -> Path:
    """``benchmarks/`` of the source tree (editable install), else of the working directory."""
    for root in (PACKAGE_DIR.parent, Path.cwd()):
        if (root / "benchmarks").is_dir():
            return root / "benchmarks"
    return Path.cwd() / "benchmarks"


def scenario_files() -> list[Path]:
    """The bundled scenario files."""
    return sorted((benchmarks_dir() / "scenarios").glob("*.toml"))


def profile_files() -> list[Path]:
    """The bundled profiles, one per (plant, robot): ``workbench/profiles/<plant>-<robot>.toml``."""
    return sorted((PACKAGE_DIR / "profiles").glob("*.toml"))


def suite_files() -> list[Path]:
    """The bundled suite files."""
    return sorted((benchmarks_dir() / "suites").glob("*.toml"))


def resolve_config(name: str | None, kind: str = "scenarios") -> Path | None:
    """A config path: as given if it exists, else a bundled file of that name.

    Raises:
        ConfigError: neither exists; the message lists the bundled names of ``kind``.
    """
    if name is None:
        return None
    path = Path(name)
    if path.exists():
        return path
    folder = benchmarks_dir() / kind
    for candidate in (folder / name, folder / f"{name}.toml"):
        if candidate.exists():
            return candidate
    bundled = ", ".join(sorted(p.stem for p in folder.glob("*.toml"))) or "none found"
    raise ConfigError(f"{name}: no such configuration file, nor a bundled one; bundled {kind}: {bundled}")
