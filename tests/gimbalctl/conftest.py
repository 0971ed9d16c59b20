"""Hypothesis runs derandomized, so the suite gives the same verdict every run."""

from hypothesis import settings

settings.register_profile("deterministic", derandomize=True, deadline=None,
                          database=None, max_examples=100)
settings.load_profile("deterministic")
