"""Test-wide settings: one BLAS thread (see :mod:`sim.threads`), no rerun analytics, Agg plots."""

from __future__ import annotations

import os

from rmipp.sim.threads import limit_loaded_blas, set_single_thread_environment

set_single_thread_environment()
os.environ.setdefault("CI", "1")  # the rerun CLI writes no analytics file
os.environ.setdefault("MPLBACKEND", "Agg")
limit_loaded_blas()
