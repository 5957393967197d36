"""``[attack] shape``: the smooth-bias keys belong to ``shape = "smooth"`` only."""

from __future__ import annotations

from typing import Any

from rmipp.sim.mission.scenario.checks import Report

__all__ = ["SMOOTH_KEYS", "check_injection"]

#: The ``[attack]`` keys that only a smooth bias may set.
SMOOTH_KEYS = ("smooth_signal", "smooth_length")


def check_injection(tables: dict[str, dict[str, Any]], report: Report) -> None:
    """Report a smooth-bias key set without ``attack.shape = "smooth"``."""
    attack = tables["attack"]
    if attack.get("shape") == "smooth":
        return
    for key in SMOOTH_KEYS:
        if attack.get(key) is not None:
            report(f"attack.{key}", "set only with attack.shape = 'smooth'")
