"""Benchmarks run as the CLI does: one BLAS thread (see :mod:`sim.threads`)."""

from __future__ import annotations

from rmipp.sim.threads import limit_loaded_blas, set_single_thread_environment

set_single_thread_environment()
limit_loaded_blas()
