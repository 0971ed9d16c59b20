"""Orientations: quaternions, Euler sequences, targets, frames, regions of attitudes."""
