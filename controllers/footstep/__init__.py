"""Discrete footstep stages."""
