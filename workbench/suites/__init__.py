"""Benchmark suites: expansion of suite files into runs, execution, the results folder."""

from workbench.suites.suite import Expansion, RunOptions, RunSpec, Suite, expand, load_suite, run_id

__all__ = ["Expansion", "RunOptions", "RunSpec", "Suite", "expand", "load_suite", "run_id"]
