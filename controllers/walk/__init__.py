"""Monolithic walk generators from other libraries, behind the LocomotionStage interface."""
