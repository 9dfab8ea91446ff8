"""Continuous COM stages."""
