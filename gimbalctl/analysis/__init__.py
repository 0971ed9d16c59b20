"""Gimbal-lock analysis of a mechanism: where it locks, how the axis orders rank."""
