"""Errors of the workbench harness."""

from __future__ import annotations

from controllers.params import ParameterError


class ConfigError(ParameterError):
    """A configuration file, ``--set`` value or suite is invalid; the message is one line."""


class RunError(RuntimeError):
    """A simulation could not be run."""
