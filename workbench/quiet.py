"""Keeping C++ libraries' console output (PyBullet, PlaCo) out of the CLI's output."""

from controllers.quiet import silenced_fds

__all__ = ["silenced_fds"]
