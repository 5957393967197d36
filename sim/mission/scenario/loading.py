"""Loading: TOML files and mappings in, validated :class:`Scenario` out; overrides by dotted key;
the scenario back to plain data."""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rmipp.sim.mission.scenario.checks import _INVALID, Report, _got, plain, safe_name
from rmipp.sim.mission.scenario.consistency import _cross_check
from rmipp.sim.mission.scenario.errors import MAX_PROBLEMS, ScenarioError
from rmipp.sim.mission.scenario.fields import (
    _check_unknown,
    _checked_fields,
    _dump_fields,
    _parse_fields,
    _suggestion,
)
from rmipp.sim.mission.scenario.generated import expand_generator
from rmipp.sim.mission.scenario.injection import check_injection
from rmipp.sim.mission.scenario.raster import check_raster
from rmipp.sim.mission.scenario.schema import _TABLES, _TOP_KEYS, Scenario

#: A scenario file is a few kilobytes; anything past this is refused unread.
MAX_FILE_BYTES = 1024 * 1024
#: The longest array a scenario may hold (obstacles, positions); no setting needs more.
MAX_ARRAY = 1000
#: The deepest nesting of tables and arrays a scenario may hold.
MAX_DEPTH = 8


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
    count = 0

    def report(key: str, message: str) -> None:
        nonlocal count
        count += 1
        if len(problems) < MAX_PROBLEMS:
            problems.append(f"{key}: {message}")

    if not isinstance(mapping, Mapping):
        raise ScenarioError([f"expected a table of settings, {_got(mapping)}"], source)
    _check_sizes(mapping, "", report)
    if count:  # too long to check element by element
        raise ScenarioError(problems, source, count)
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

    expand_generator(tables, report)  # [world] generator: the obstacles drawn from its seed
    check_raster(tables, source, report)  # [field] source = "raster": the file and its window
    check_injection(tables, report)  # [attack] shape = "smooth": its keys
    derived = _cross_check(tables, report)
    if count:
        raise ScenarioError(problems, source, count)

    default_name = "scenario" if source.startswith("<") else safe_name(Path(source).stem)
    tables["team"].update(derived)
    built = {table: cls(**tables[table]) for table, cls in _TABLES.items()}
    return Scenario(
        name=top.get("name", default_name),
        description=top.get("description", ""),
        seed=top.get("seed", 0),
        source=source,
        **built,
    )


def _check_sizes(value: Any, key: str, report: Report, depth: int = 0) -> None:
    """Refuse arrays longer than :data:`MAX_ARRAY` and nesting deeper than :data:`MAX_DEPTH`,
    before any element is checked (a four-million-entry list gives one line, not millions)."""
    where = key or "the scenario"
    if depth > MAX_DEPTH:
        report(where, f"nested deeper than {MAX_DEPTH} levels; no setting needs that")
        return
    if isinstance(value, Mapping):
        for k, v in value.items():
            _check_sizes(v, f"{key}.{k}" if key else str(k), report, depth + 1)
    elif isinstance(value, list | tuple):
        if len(value) > MAX_ARRAY:
            report(where, f"an array of {len(value)} entries; at most {MAX_ARRAY} are allowed")
            return
        for i, v in enumerate(value):
            _check_sizes(v, f"{key}[{i}]", report, depth + 1)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Raises
    ------
    FileNotFoundError
        When the file does not exist.
    ScenarioError
        On a TOML syntax error, an empty file, a file larger than :data:`MAX_FILE_BYTES` or
        any invalid setting (all of them listed).
    """
    path = Path(path)
    source = str(path)
    with path.open("rb") as fh:
        text = fh.read(MAX_FILE_BYTES + 1)
    if len(text) > MAX_FILE_BYTES:
        raise ScenarioError(
            [
                f"the file is larger than {MAX_FILE_BYTES // 1024} KiB; a scenario is a few "
                f"kilobytes of settings (expected a smaller file)"
            ],
            source,
        )
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"invalid TOML syntax: {exc}"], source) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError([f"not UTF-8 text: {exc}"], source) from None
    if not data:
        raise ScenarioError(
            [
                "the file sets nothing (it is empty or only comments); expected at least a "
                "name or one table (every key has a default, see scenarios/quickstart.toml)"
            ],
            source,
        )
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
        if table == "faults" and not scenario.faults.any:
            continue  # no fault: written exactly as before the table existed
        out[table] = _dump_fields(getattr(scenario, table))
    if scenario.world.generator is not None:
        out["world"].pop("obstacles", None)  # drawn from the generator keys when read back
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
            data[parts[0]] = plain(value)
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
        value = plain(value)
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
