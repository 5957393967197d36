"""Parsing and dumping the checked fields of a table's dataclass, with "did you mean" hints for
unknown keys."""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Mapping
from typing import Any

from rmipp.sim.mission.scenario.checks import (
    _INVALID,
    Report,
)


def _checked_fields(cls: type) -> list[dataclasses.Field[Any]]:
    return [f for f in dataclasses.fields(cls) if "check" in f.metadata]


def _all_dotted_keys() -> list[str]:
    """Every key of the schema, dotted (``"radio.shadowing_std"``).

    Imported here, not at the top: the schema is built from the tables, whose obstacles are
    parsed with this module.
    """
    from rmipp.sim.mission.scenario.schema import _TABLES, _TOP_KEYS

    keys = list(_TOP_KEYS)
    for table, cls in _TABLES.items():
        keys += [f"{table}.{f.name}" for f in _checked_fields(cls)]
    return keys


def _suggestion(key: str, prefix: str, local: list[str]) -> str:
    """A "did you mean" hint for an unknown ``key`` in the table ``prefix``."""
    close = difflib.get_close_matches(key, local, n=1, cutoff=0.6)
    if close:
        return f"; did you mean '{prefix}{close[0]}'?"
    everywhere = _all_dotted_keys()
    leaves = {k.rsplit(".", 1)[-1]: k for k in everywhere}
    close = difflib.get_close_matches(key, list(leaves), n=1, cutoff=0.75)
    if close:
        return f"; did you mean '{leaves[close[0]]}' (in another table)?"
    return "; valid keys here: " + ", ".join(local)


def _check_unknown(raw: Mapping[str, Any], prefix: str, known: list[str], report: Report) -> None:
    for key in raw:
        if key not in known:
            report(f"{prefix}{key}", "unknown key" + _suggestion(str(key), prefix, known))


def _parse_fields(cls: type, raw: Mapping[str, Any], prefix: str, report: Report) -> dict:
    """Parse the checked fields of ``cls`` from ``raw``; invalid ones are left out."""
    checked = _checked_fields(cls)
    _check_unknown(raw, f"{prefix}.", [f.name for f in checked], report)
    values: dict[str, Any] = {}
    for f in checked:
        if f.name in raw:
            value = f.metadata["check"].parse(raw[f.name], f"{prefix}.{f.name}", report)
            if value is not _INVALID:
                values[f.name] = value
        else:
            values[f.name] = f.default
    return values


def _dump_fields(obj: Any) -> dict[str, Any]:
    out = {}
    for f in _checked_fields(type(obj)):
        value = f.metadata["check"].dump(getattr(obj, f.name))
        if value is not None:
            out[f.name] = value
    return out
