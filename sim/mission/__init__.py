"""The mission: scenario schema, the Algorithm 1 loop, meetings, observers, recording, results.

Uses :mod:`rmipp.sim.physics`, :mod:`rmipp.planning` and :mod:`rmipp.resilience`.
"""
