"""The workbench harness: configuration, control loop, plants, metrics, suites, reports."""

__version__ = "0.1.0"
