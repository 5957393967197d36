"""One formatter of pydantic's :class:`~pydantic_core.ValidationError`: a problem line per
error, ``"<dotted key>: <what is wrong and what was expected>"``.

The key comes from the error's location (``("world", "obstacles", 0, "centre")`` is
``world.obstacles[0].centre``; the tags of the tagged unions of :mod:`.values` are left out);
what the key expects from the :class:`~rmipp.sim.mission.scenario.values.Expect` of the type at
that location, found by walking the scenario's annotated types along it. Unknown keys get a
"did you mean" hint, from the table's own keys first, then from every table.
"""

import dataclasses
import difflib
import functools
import types
import typing
from collections.abc import Mapping
from typing import Annotated, Any, get_args, get_origin

from pydantic import Tag

from rmipp.sim.mission.scenario.values import PROBLEM, Expect, file_keys

#: Pydantic error types of a value of the right type outside its range.
RANGE_ERRORS = frozenset({"greater_than", "greater_than_equal", "less_than", "less_than_equal",
                          "finite_number"})

Location = tuple[str | int, ...]


def plain(value: Any) -> Any:
    """``value`` with numpy scalars and arrays turned into Python numbers and lists (so that
    messages show ``1.3``, never ``np.float64(1.3)``); other values unchanged."""
    if hasattr(value, "tolist") and type(value).__module__ == "numpy":
        return value.tolist()
    if isinstance(value, tuple | list) and any(plain(v) is not v for v in value):
        return [plain(v) for v in value]
    return value


def _type_name(value: Any) -> str:
    for kind, label in ((bool, "boolean"), (int, "integer"), (float, "float"), (str, "string"),
                        (list | tuple, "array"), (Mapping, "table")):
        if isinstance(value, kind):
            return label
    return type(value).__name__


def show(value: Any) -> str:
    """A short TOML-like rendering of a raw value for messages."""
    value = plain(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, Mapping):
        return "a table"
    text = repr(list(value)) if isinstance(value, tuple) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def got(value: Any) -> str:
    """``got float 1.5``: the type and the value."""
    value = plain(value)
    return f"got {_type_name(value)} {show(value)}"


def dotted(path: Location) -> str:
    """``world.obstacles[0].centre`` from ``("world", "obstacles", 0, "centre")``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _unwrap(tp: Any) -> tuple[Any, tuple[Any, ...]]:
    """The type under ``Annotated`` and its metadata (nested ``Annotated`` are flat)."""
    if get_origin(tp) is Annotated:
        return tp.__origin__, tp.__metadata__
    return tp, ()


def expectation(tp: Any) -> Expect | None:
    """The last :class:`Expect` of an annotated type (of its one member besides None for an
    optional type), or None."""
    base, metadata = _unwrap(tp)
    if not metadata and get_origin(base) in (typing.Union, types.UnionType):
        others = [m for m in get_args(base) if m is not type(None)]
        return expectation(others[0]) if len(others) == 1 else None
    found = [m for m in metadata if isinstance(m, Expect)]
    return found[-1] if found else None


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls, include_extras=True)


def _step(tp: Any, part: str | int) -> tuple[Any, bool]:
    """The type one location part below ``tp``, and whether the part was a union's tag."""
    base = _unwrap(tp)[0]
    if get_origin(base) in (typing.Union, types.UnionType):
        members = get_args(base)
        for member in members:
            if any(isinstance(m, Tag) and m.tag == part for m in _unwrap(member)[1]):
                return member, True
        others = [m for m in members if m is not type(None)]
        return _step(others[0], part) if len(others) == 1 else (None, False)
    if isinstance(part, str) and dataclasses.is_dataclass(base):
        return _hints(base).get(part), False
    if isinstance(part, int) and get_origin(base) is tuple:
        args = get_args(base)
        if len(args) == 2 and args[1] is Ellipsis:
            return args[0], False
        return (args[part] if 0 <= part < len(args) else None), False
    return None, False


def walk(root: type, loc: Location) -> tuple[Location, list[Any]]:
    """The location without union tags, and the type at each of its prefixes (``types[0]``
    is ``root``; None past what the types describe)."""
    path: list[str | int] = []
    found: list[Any] = [root]
    for part in loc:
        below, tag = _step(found[-1], part) if found[-1] is not None else (None, False)
        if tag:
            found[-1] = below
        else:
            path.append(part)
            found.append(below)
    return tuple(path), found


def _dataclass_of(tp: Any) -> type | None:
    base = _unwrap(tp)[0]
    return base if dataclasses.is_dataclass(base) else None


def problem_line(root: type, error: Mapping[str, Any]) -> tuple[Location, str]:
    """The location (without tags) and the message of one pydantic error (an item of
    ``ValidationError.errors()``) of a validation of ``root``."""
    path, found = walk(root, tuple(error["loc"]))
    kind, value = error["type"], error.get("input")
    expect = expectation(found[-1])
    if kind == PROBLEM or kind.startswith(f"{PROBLEM}_"):
        return path, error["msg"]
    if kind in ("unexpected_keyword_argument", "extra_forbidden"):
        return path, "unknown key" + suggestion(root, path, found[-2])
    if kind == "missing" and path and isinstance(path[-1], int):  # a fixed array, too short
        return path[:-1], f"expected {_text(found[-2])}, {got(value)}"
    if kind == "missing":
        parent = expectation(found[-2]) if len(found) > 1 else None
        return path, parent.missing if parent and parent.missing else "missing"
    if expect is None and _dataclass_of(found[-1]) is not None:
        return path, f"expected a table [{dotted(path)}], {got(value)}"
    if expect is None:
        return path, error["msg"]
    if kind in RANGE_ERRORS and not expect.typed:
        return path, f"expected {expect.text}, got {show(value)}"
    if kind == "literal_error" and isinstance(value, str):
        close = difflib.get_close_matches(value, expect.options, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return path, f"expected {expect.text}, got {value!r}{hint}"
    return path, f"expected {expect.text}, {got(value)}"


def _text(tp: Any) -> str:
    expect = expectation(tp)
    return expect.text if expect else "an array"


def all_keys(root: type) -> list[str]:
    """Every key of the file, dotted (``"radio.shadowing_std"``): the top-level keys, then
    those of each table."""
    keys = []
    for key in file_keys(root):
        inner = _dataclass_of(_hints(root)[key])
        keys += [f"{key}.{k}" for k in file_keys(inner)] if inner else [key]
    return keys


def suggestion(root: type, path: Location, parent: Any) -> str:
    """A "did you mean" hint for the unknown key at ``path`` (in the table of type
    ``parent``)."""
    key, prefix = str(path[-1]), dotted(path[:-1])
    prefix = f"{prefix}." if prefix else ""
    cls = _dataclass_of(parent)
    local = file_keys(cls) if cls is not None else []
    close = difflib.get_close_matches(key, local, n=1, cutoff=0.6)
    if close:
        return f"; did you mean '{prefix}{close[0]}'?"
    leaves = {k.rsplit(".", 1)[-1]: k for k in all_keys(root)}
    close = difflib.get_close_matches(key, list(leaves), n=1, cutoff=0.75)
    if close:
        return f"; did you mean '{leaves[close[0]]}' (in another table)?"
    return "; valid keys here: " + ", ".join(local)
