"""Test support for sgda-spec and code built on it: Hypothesis strategies in ``strategies``."""
