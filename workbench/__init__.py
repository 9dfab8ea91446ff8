"""The workbench harness: configuration, control loop, plants, metrics, suites, reports."""

import controllers as _controllers  # noqa: F401 - first: its guard checks a compiled build (workbench compile)

__version__ = "0.1.0"
