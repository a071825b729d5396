"""Arm kinematic models."""
