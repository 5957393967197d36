"""Loading: TOML files and mappings in, validated :class:`Scenario` out; overrides by dotted key;
the scenario back to plain data."""

import dataclasses
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import TypeAdapter, ValidationError

from rmipp.sim.mission.scenario.errors import ScenarioError
from rmipp.sim.mission.scenario.formatting import dotted, got, plain, problem_line, suggestion
from rmipp.sim.mission.scenario.schema import CHECK, CROSS, TABLES, Scenario
from rmipp.sim.mission.scenario.values import file_keys, safe_name

#: A scenario file is a few kilobytes; anything past this is refused unread.
MAX_FILE_BYTES = 1024 * 1024
#: The longest array a scenario may hold (obstacles, positions); no setting needs more.
MAX_ARRAY = 1000
#: The deepest nesting of tables and arrays a scenario may hold.
MAX_DEPTH = 8
#: Validations of a file with invalid keys, each with the keys found invalid so far at their
#: defaults, to find the problems across the valid keys too (:mod:`.consistency`).
MAX_PASSES = 3

_ADAPTER = TypeAdapter(Scenario)
_TOP_KEYS = [k for k in file_keys(Scenario) if k not in TABLES]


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
    if not isinstance(mapping, Mapping):
        raise ScenarioError([f"expected a table of settings, {got(mapping)}"], source)
    problems = _sizes(mapping, "")
    if problems:  # too long to check element by element
        raise ScenarioError(problems, source)
    data, problems = _file_data(mapping)
    if "name" not in data:
        data["name"] = "scenario" if source.startswith("<") else safe_name(Path(source).stem)
    data["source"] = source
    return _validate(data, problems, source)


def _file_data(mapping: Mapping[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """The mapping as plain dicts, without the keys that the loader fills (reported as
    unknown: ``source``, ``team.start_positions``, ...)."""
    data, problems = dict(mapping), []
    for table in ("", *TABLES):
        raw = data if not table else data.get(table)
        if not isinstance(raw, Mapping):
            continue
        cls = TABLES.get(table, Scenario)
        raw = dict(raw)
        for key in [k for k in raw if k in _derived(cls)]:
            path = (table, key) if table else (key,)
            problems.append(f"{dotted(path)}: unknown key" + suggestion(Scenario, path, cls))
            del raw[key]
        if table:
            data[table] = raw
        else:
            data = raw
    return data, problems


def _validate(data: dict[str, Any], problems: list[str], source: str) -> Scenario:
    """Validate ``data``; on problems, again with the invalid keys at their defaults (and the
    checks across keys told which they were), up to :data:`MAX_PASSES` times."""
    invalid: set[str] = set()
    for _ in range(MAX_PASSES):
        try:
            scenario = _ADAPTER.validate_python(data, context={CHECK: frozenset(invalid)})
        except ValidationError as exc:
            again = False
            for error in exc.errors(include_url=False):
                path, message = problem_line(Scenario, error)
                problems.append(f"{dotted(path) or 'the scenario'}: {message}")
                if error["type"] == CROSS:
                    continue  # found with every key valid: another pass finds nothing new
                again = True
                key = path[:2] if path and path[0] in TABLES and len(path) > 1 else path[:1]
                if error["type"] not in ("unexpected_keyword_argument", "extra_forbidden"):
                    invalid.add(dotted(key))
                data = _without(data, key)
            if again:
                continue
        if not problems:
            return scenario
        break
    raise ScenarioError(problems, source)


def _without(data: dict[str, Any], key: tuple[str | int, ...]) -> dict[str, Any]:
    """``data`` without the top-level key or table key ``key``."""
    out = dict(data)
    if len(key) == 1:
        out.pop(str(key[0]), None)
    elif isinstance(out.get(key[0]), Mapping):
        out[str(key[0])] = {k: v for k, v in out[str(key[0])].items() if k != key[1]}
    return out


def _sizes(value: Any, key: str, depth: int = 0) -> list[str]:
    """Refuse arrays longer than :data:`MAX_ARRAY` and nesting deeper than :data:`MAX_DEPTH`,
    before any element is checked (a four-million-entry list gives one line, not millions)."""
    where = key or "the scenario"
    if depth > MAX_DEPTH:
        return [f"{where}: nested deeper than {MAX_DEPTH} levels; no setting needs that"]
    if isinstance(value, Mapping):
        return [p for k, v in value.items()
                for p in _sizes(v, f"{key}.{k}" if key else str(k), depth + 1)]
    if isinstance(value, list | tuple):
        if len(value) > MAX_ARRAY:
            return [f"{where}: an array of {len(value)} entries; at most {MAX_ARRAY} are allowed"]
        return [p for i, v in enumerate(value) for p in _sizes(v, f"{key}[{i}]", depth + 1)]
    return []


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
        raise ScenarioError([f"the file is larger than {MAX_FILE_BYTES // 1024} KiB; a scenario "
                             f"is a few kilobytes of settings (expected a smaller file)"], source)
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"invalid TOML syntax: {exc}"], source) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError([f"not UTF-8 text: {exc}"], source) from None
    if not data:
        raise ScenarioError(["the file sets nothing (it is empty or only comments); expected at "
                             "least a name or one table (every key has a default, see "
                             "scenarios/quickstart.toml)"], source)
    return parse_scenario(data, source=source)


def _derived(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls) if f.metadata.get("derived")]


#: What :func:`scenario_to_dict` leaves out: the derived fields.
_EXCLUDE: dict[str, Any] = {
    **{key: True for key in _derived(Scenario)},
    **{table: dict.fromkeys(_derived(cls), True) for table, cls in TABLES.items() if _derived(cls)},
}


def _lists(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _lists(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_lists(v) for v in value]
    return value


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The scenario as plain TOML-compatible data; ``parse_scenario`` of it is equal to it.

    Derived fields (the resolved positions) and ``source`` are left out; an unlimited budget is
    written as ``inf``; absent optional values are omitted; so is the ``[faults]`` table when it
    holds no fault (scenarios without faults are written exactly as before it existed).
    """
    data = _ADAPTER.dump_python(scenario, exclude_none=True, exclude=_EXCLUDE)
    if not scenario.faults.any:
        del data["faults"]
    if scenario.world.generator is not None:
        del data["world"]["obstacles"]  # drawn from the generator keys when read back
    return _lists(data)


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
    data.setdefault("faults", {})
    problems: list[str] = []
    for key, value in overrides.items():
        parts = str(key).split(".")
        if len(parts) == 1 and parts[0] in _TOP_KEYS:
            data[parts[0]] = plain(value)
        elif len(parts) != 2 or parts[0] not in TABLES:
            problems.append(f"{key}: unknown key; expected 'name', 'description', 'seed' or "
                            f"'<table>.<key>' with a table among {', '.join(TABLES)}")
        elif parts[1] not in file_keys(TABLES[parts[0]]):
            problems.append(f"{key}: unknown key" + suggestion(
                Scenario, tuple(parts), TABLES[parts[0]]))
        else:
            value = plain(value)
            data[parts[0]][parts[1]] = list(value) if isinstance(value, tuple) else value
    source = f"{scenario.source} (with overrides)"
    if problems:
        raise ScenarioError(problems, source)
    return dataclasses.replace(parse_scenario(data, source=source), source=scenario.source)


def list_scenarios(directory: str | Path) -> list[Path]:
    """The ``*.toml`` files of ``directory``, sorted by name."""
    directory = Path(directory)
    if not directory.is_dir():
        raise ValueError(f"scenario directory {str(directory)!r} does not exist")
    return sorted(p for p in directory.glob("*.toml") if p.is_file())
