"""Whole-body IK stages."""
