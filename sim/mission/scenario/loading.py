"""Loading: TOML files and mappings in, validated :class:`Scenario` out; overrides by dotted key;
the scenario back to plain data."""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rmipp.sim.mission.scenario.checks import (
    _INVALID,
    _got,
)
from rmipp.sim.mission.scenario.consistency import _cross_check
from rmipp.sim.mission.scenario.errors import ScenarioError
from rmipp.sim.mission.scenario.fields import (
    _check_unknown,
    _checked_fields,
    _dump_fields,
    _parse_fields,
    _suggestion,
)
from rmipp.sim.mission.scenario.schema import _TABLES, _TOP_KEYS, Scenario


def parse_scenario(mapping: Mapping[str, Any], source: str = "<string>") -> Scenario:
    """Validate a mapping (as read from TOML) and build the :class:`Scenario`.

    Parameters
    ----------
    mapping : Mapping
        Top-level keys ``name``, ``description``, ``seed`` and the tables of the schema.
    source : str
        Where the mapping came from, for messages; its stem is the default ``name``.

    Raises
    ------
    ScenarioError
        Listing every problem found.
    """
    problems: list[str] = []

    def report(key: str, message: str) -> None:
        problems.append(f"{key}: {message}")

    if not isinstance(mapping, Mapping):
        raise ScenarioError([f"expected a table of settings, {_got(mapping)}"], source)
    _check_unknown(mapping, "", [*_TOP_KEYS, *_TABLES], report)
    top: dict[str, Any] = {}
    for key, check in _TOP_KEYS.items():
        if key in mapping:
            value = check.parse(mapping[key], key, report)
            if value is not _INVALID:
                top[key] = value
    tables: dict[str, dict[str, Any]] = {}
    for table, cls in _TABLES.items():
        raw = mapping.get(table, {})
        if not isinstance(raw, Mapping):
            report(table, f"expected a table [{table}], {_got(raw)}")
            tables[table] = {}
            continue
        tables[table] = _parse_fields(cls, raw, table, report)

    derived = _cross_check(tables, report)
    if problems:
        raise ScenarioError(problems, source)

    default_name = "scenario" if source.startswith("<") else Path(source).stem
    tables["team"].update(derived)
    built = {table: cls(**tables[table]) for table, cls in _TABLES.items()}
    return Scenario(
        name=top.get("name", default_name),
        description=top.get("description", ""),
        seed=top.get("seed", 0),
        source=source,
        **built,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Raises
    ------
    FileNotFoundError
        When the file does not exist.
    ScenarioError
        On a TOML syntax error or any invalid setting (all of them listed).
    """
    path = Path(path)
    source = str(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"invalid TOML syntax: {exc}"], source) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError([f"not UTF-8 text: {exc}"], source) from None
    return parse_scenario(data, source=source)


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The scenario as plain TOML-compatible data; ``parse_scenario`` of it is equal to it.

    Derived fields (the resolved positions) and ``source`` are left out; an unlimited budget is
    written as ``inf``; absent optional values are omitted.
    """
    out: dict[str, Any] = {
        "name": scenario.name,
        "description": scenario.description,
        "seed": scenario.seed,
    }
    for table in _TABLES:
        out[table] = _dump_fields(getattr(scenario, table))
    return out


def with_overrides(scenario: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """A copy of ``scenario`` with dotted keys replaced, validated again.

    Parameters
    ----------
    scenario : Scenario
    overrides : Mapping
        ``{"motion.noise_scale": 0.5, "consensus.rule": "linear", "seed": 3, ...}``.

    Raises
    ------
    ScenarioError
        When a key is unknown (with a suggestion) or the result is invalid.
    """
    data = scenario_to_dict(scenario)
    problems: list[str] = []
    for dotted, value in overrides.items():
        parts = str(dotted).split(".")
        if len(parts) == 1 and parts[0] in _TOP_KEYS:
            data[parts[0]] = value
            continue
        if len(parts) != 2 or parts[0] not in _TABLES:
            problems.append(
                f"{dotted}: unknown key; expected 'name', 'description', 'seed' or "
                f"'<table>.<key>' with a table among {', '.join(_TABLES)}"
            )
            continue
        table, key = parts
        known = [f.name for f in _checked_fields(_TABLES[table])]
        if key not in known:
            problems.append(f"{dotted}: unknown key" + _suggestion(key, f"{table}.", known))
            continue
        data[table][key] = list(value) if isinstance(value, tuple) else value
    source = f"{scenario.source} (with overrides)"
    if problems:
        raise ScenarioError(problems, source)
    result = parse_scenario(data, source=source)
    return dataclasses.replace(result, source=scenario.source)


def list_scenarios(directory: str | Path) -> list[Path]:
    """The ``*.toml`` files of ``directory``, sorted by name."""
    directory = Path(directory)
    if not directory.is_dir():
        raise ValueError(f"scenario directory {str(directory)!r} does not exist")
    return sorted(p for p in directory.glob("*.toml") if p.is_file())
