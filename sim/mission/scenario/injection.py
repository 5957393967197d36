"""``[attack] shape``: the smooth-bias keys belong to ``shape = "smooth"`` only."""

from typing import Any

__all__ = ["SMOOTH_KEYS", "check_injection"]

#: The ``[attack]`` keys that only a smooth bias may set.
SMOOTH_KEYS = ("smooth_signal", "smooth_length")


def check_injection(sc: Any, out: Any) -> None:
    """Report a smooth-bias key set without ``attack.shape = "smooth"`` (``out``: the
    validator's :class:`~.consistency.Findings`)."""
    if sc.attack.shape == "smooth":
        return
    for key in SMOOTH_KEYS:
        if getattr(sc.attack, key) is not None:
            out.add(f"attack.{key}", "set only with attack.shape = 'smooth'", "attack.shape")
