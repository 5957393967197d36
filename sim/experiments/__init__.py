"""Experiments: the Monte Carlo runner, the paper's tables and the figures.

Uses :mod:`rmipp.sim.mission` and below; the command line sits above it.
"""
