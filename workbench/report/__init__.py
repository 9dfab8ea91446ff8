"""Plots and reports: the only part of the workbench that knows about matplotlib and HTML."""
