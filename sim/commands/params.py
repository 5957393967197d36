"""``KEY=VALUE`` options of the command line: ``sweep --param KEY=V1,V2,...`` and
``run --set KEY=VALUE``, one syntax for both.

A value is a TOML scalar (number, boolean, quoted string) or an array of scalars (``[2, 4]``,
for ranges such as ``attack.injection``); a bare word is a string. The keys are the scenario's
dotted keys, applied with :func:`rmipp.sim.mission.scenario.with_overrides`, which checks them.
"""

from __future__ import annotations

import tomllib
from typing import Any

__all__ = ["parse_param", "parse_setting", "parse_value", "split_values"]


def parse_value(text: str) -> Any:
    """A TOML scalar or an array of scalars; a bare word is a string."""
    token = text.strip()
    if not token:
        raise ValueError("empty value")
    try:
        value = tomllib.loads(f"v = {token}")["v"]
    except tomllib.TOMLDecodeError:
        return token
    if isinstance(value, dict) or (
        isinstance(value, list) and any(isinstance(v, dict | list) for v in value)
    ):
        raise ValueError(f"{token!r} is not a scalar or an array of scalars")
    return value


def split_values(text: str) -> list[str]:
    """Split ``V1,V2,...`` at the commas outside brackets (``[2,4],[8,16]`` -> two values)."""
    parts, depth, current = [], 0, ""
    for char in text:
        depth += (char == "[") - (char == "]")
        if char == "," and depth == 0:
            parts.append(current)
            current = ""
        else:
            current += char
    return [*parts, current]


def parse_param(text: str, option: str = "--param") -> tuple[str, list[Any]]:
    """``"motion.noise_scale=0,0.5,1"`` -> ``("motion.noise_scale", [0, 0.5, 1])``;
    ``"attack.injection=[2,4],[8,16]"`` -> ``("attack.injection", [[2, 4], [8, 16]])``."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key or not values.strip():
        raise ValueError(f"{option} {text!r}: expected KEY=V1,V2,... "
                         "(e.g. motion.noise_scale=0,1)")
    try:
        parsed = [parse_value(v) for v in split_values(values)]
    except ValueError as exc:
        raise ValueError(f"{option} {key}: {exc}") from None
    if len(set(map(repr, parsed))) != len(parsed):
        raise ValueError(f"{option} {key}: repeated values {values}")
    return key, parsed


def parse_setting(text: str, option: str = "--set") -> tuple[str, Any]:
    """``"motion.noise_scale=0.5"`` -> ``("motion.noise_scale", 0.5)``: one value of the
    :func:`parse_param` syntax (an array ``[2, 4]`` is one value)."""
    key, values = parse_param(text, option)
    if len(values) != 1:
        raise ValueError(f"{option} {text!r}: expected one value, got {len(values)} (KEY=VALUE; "
                         "a list of values is a sweep: rmipp sweep --param)")
    return key, values[0]
