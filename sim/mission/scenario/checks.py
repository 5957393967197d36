"""Value checkers: each parses one raw TOML value, reports problems (``report(key, message)``)
and returns the converted value (or ``_INVALID``); each dumps a converted value back to
TOML-compatible data. A dataclass field names its checker in its metadata (:func:`_meta`)."""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

Point = tuple[float, float]
Report = Callable[[str, str], None]

#: Returned by a checker for a value it reported; never stored in a scenario.
_INVALID: Any = object()


def plain(value: Any) -> Any:
    """``value`` with numpy scalars and arrays turned into Python numbers and lists (so that
    messages show ``1.3``, never ``np.float64(1.3)``); other values unchanged."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple | list):
        return [plain(v) for v in value] if any(_is_numpy(v) for v in value) else value
    return value


def _is_numpy(value: Any) -> bool:
    return isinstance(value, np.generic | np.ndarray) or (
        isinstance(value, tuple | list) and any(_is_numpy(v) for v in value)
    )


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "float"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list | tuple):
        return "array"
    if isinstance(value, Mapping):
        return "table"
    return type(value).__name__


def _show(value: Any) -> str:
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


def _got(value: Any) -> str:
    value = plain(value)
    return f"got {_type_name(value)} {_show(value)}"


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _num(x: float) -> str:
    return f"{x:g}"


class _Real:
    """A finite float (an integer is accepted) inside an optional interval."""

    def __init__(
        self,
        lo: float | None = None,
        hi: float | None = None,
        *,
        lo_open: bool = False,
        hi_open: bool = False,
    ) -> None:
        self.lo, self.hi, self.lo_open, self.hi_open = lo, hi, lo_open, hi_open

    def expected(self) -> str:
        if self.lo is not None and self.hi is not None:
            left = "(" if self.lo_open else "["
            right = ")" if self.hi_open else "]"
            return f"a number in {left}{_num(self.lo)}, {_num(self.hi)}{right}"
        if self.lo is not None:
            return f"a number {'>' if self.lo_open else '>='} {_num(self.lo)}"
        if self.hi is not None:
            return f"a number {'<' if self.hi_open else '<='} {_num(self.hi)}"
        return "a finite number"

    def in_range(self, x: float) -> bool:
        if not math.isfinite(x):
            return False
        if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
            return False
        return not (self.hi is not None and (x > self.hi or (self.hi_open and x == self.hi)))

    def parse(self, value: Any, key: str, report: Report) -> Any:
        if not _is_number(value):
            report(key, f"expected {self.expected()}, {_got(value)}")
            return _INVALID
        x = float(value)
        if not self.in_range(x):
            report(key, f"expected {self.expected()}, got {_show(value)}")
            return _INVALID
        return x

    def dump(self, value: Any) -> Any:
        return value


class _Int:
    """An integer (not a boolean, not a float) inside an optional interval."""

    def __init__(self, lo: int | None = None, hi: int | None = None) -> None:
        self.lo, self.hi = lo, hi

    def expected(self) -> str:
        if self.lo is not None and self.hi is not None:
            return f"an integer in [{self.lo}, {self.hi}]"
        if self.lo is not None:
            return f"an integer >= {self.lo}"
        return "an integer"

    def parse(self, value: Any, key: str, report: Report) -> Any:
        if isinstance(value, bool) or not isinstance(value, int):
            report(key, f"expected {self.expected()}, {_got(value)}")
            return _INVALID
        if (self.lo is not None and value < self.lo) or (self.hi is not None and value > self.hi):
            report(key, f"expected {self.expected()}, got {value}")
            return _INVALID
        return value

    def dump(self, value: Any) -> Any:
        return value


class _Bool:
    def parse(self, value: Any, key: str, report: Report) -> Any:
        if not isinstance(value, bool):
            report(key, f"expected true or false, {_got(value)}")
            return _INVALID
        return value

    def dump(self, value: Any) -> Any:
        return value


class _Text:
    def parse(self, value: Any, key: str, report: Report) -> Any:
        if not isinstance(value, str):
            report(key, f"expected a string, {_got(value)}")
            return _INVALID
        return value

    def dump(self, value: Any) -> Any:
        return value


#: The characters of a scenario name: it names files (``runs/<name>-<seed>.rrd``).
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}")


def safe_name(text: str) -> str:
    """``text`` made into a valid scenario name: unsafe characters become ``_``."""
    name = re.sub(r"[^A-Za-z0-9_.+-]", "_", text)[:100].replace("..", "__")
    if not name or not NAME_PATTERN.fullmatch(name):
        name = "_" + name[:99]
    return name


class _Name:
    """A scenario name: used in file names, so 1-100 letters, digits and ``_ . + -``, not
    starting with ``.``, ``+`` or ``-``, no ``..``: never a path (no ``/``, no absolute name)."""

    def parse(self, value: Any, key: str, report: Report) -> Any:
        if not isinstance(value, str):
            report(key, f"expected a string, {_got(value)}")
            return _INVALID
        if not NAME_PATTERN.fullmatch(value) or ".." in value:
            report(
                key,
                f"expected a file-name-safe name (1-100 letters, digits, '_', '.', '+', '-', "
                f"not starting with '.', '+' or '-', no '..', no '/'), got {_show(value)}",
            )
            return _INVALID
        return value

    def dump(self, value: Any) -> Any:
        return value


class _Choice:
    def __init__(self, *options: str) -> None:
        self.options = options

    def expected(self) -> str:
        return "one of " + ", ".join(repr(o) for o in self.options)

    def parse(self, value: Any, key: str, report: Report) -> Any:
        if not isinstance(value, str):
            report(key, f"expected {self.expected()}, {_got(value)}")
            return _INVALID
        if value not in self.options:
            close = difflib.get_close_matches(value, self.options, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            report(key, f"expected {self.expected()}, got {value!r}{hint}")
            return _INVALID
        return value

    def dump(self, value: Any) -> Any:
        return value


class _Vector:
    """A fixed-length array of numbers, each checked by ``element``; stored as a tuple."""

    def __init__(self, length: int, element: _Real, what: str = "numbers") -> None:
        self.length, self.element, self.what = length, element, what

    def parse(self, value: Any, key: str, report: Report) -> Any:
        if not isinstance(value, list | tuple) or len(value) != self.length:
            report(key, f"expected an array of {self.length} {self.what}, {_got(value)}")
            return _INVALID
        out = [self.element.parse(v, f"{key}[{i}]", report) for i, v in enumerate(value)]
        return _INVALID if any(v is _INVALID for v in out) else tuple(out)

    def dump(self, value: Any) -> Any:
        return list(value)


class _Range:
    """A number or a ``[low, high]`` interval to draw from; stored as ``(low, high)``."""

    def __init__(self, element: _Real) -> None:
        self.element = element

    def parse(self, value: Any, key: str, report: Report) -> Any:
        if _is_number(value):
            x = self.element.parse(value, key, report)
            return _INVALID if x is _INVALID else (x, x)
        if not isinstance(value, list | tuple) or len(value) != 2:
            report(
                key,
                f"expected {self.element.expected()} or an array [low, high] of such numbers, "
                f"{_got(value)}",
            )
            return _INVALID
        lo = self.element.parse(value[0], f"{key}[0]", report)
        hi = self.element.parse(value[1], f"{key}[1]", report)
        if lo is _INVALID or hi is _INVALID:
            return _INVALID
        if lo > hi:
            report(key, f"expected low <= high, got [{_num(lo)}, {_num(hi)}]")
            return _INVALID
        return (lo, hi)

    def dump(self, value: Any) -> Any:
        lo, hi = value
        return lo if lo == hi else [lo, hi]


class _Optional:
    """``inner`` or absent (stored as None, omitted when dumped)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def parse(self, value: Any, key: str, report: Report) -> Any:
        return self.inner.parse(value, key, report)

    def dump(self, value: Any) -> Any:
        return None if value is None else self.inner.dump(value)


class _Budget:
    """A travel budget in metres; 0 or ``inf`` (or omitting it) means unlimited."""

    def parse(self, value: Any, key: str, report: Report) -> Any:
        if not _is_number(value) or math.isnan(value) or value < 0:
            report(key, f"expected a length >= 0 in metres (0 or inf = unlimited), {_got(value)}")
            return _INVALID
        return math.inf if value == 0 else float(value)

    def dump(self, value: Any) -> Any:
        return value


class _Indices:
    """An array of distinct robot indices (integers >= 0); stored as a tuple."""

    def parse(self, value: Any, key: str, report: Report) -> Any:
        if not isinstance(value, list | tuple):
            report(key, f"expected an array of robot indices, {_got(value)}")
            return _INVALID
        ok = True
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                report(f"{key}[{i}]", f"expected a robot index (an integer >= 0), {_got(v)}")
                ok = False
        if ok and len(set(value)) != len(value):
            report(key, f"expected distinct robot indices, got {_show(value)}")
            ok = False
        return tuple(value) if ok else _INVALID

    def dump(self, value: Any) -> Any:
        return list(value)


class _Positions:
    """A named placement (e.g. ``"left"``) or an explicit array of ``[x, y]`` positions."""

    def __init__(self, *names: str) -> None:
        self.names = names
        self.point = _Vector(2, _Real(), "coordinates [x, y] in metres")

    def parse(self, value: Any, key: str, report: Report) -> Any:
        if isinstance(value, str):
            return _Choice(*self.names).parse(value, key, report)
        if not isinstance(value, list | tuple) or not value:
            report(
                key,
                f"expected {' or '.join(repr(n) for n in self.names)} or a non-empty array of "
                f"[x, y] positions, {_got(value)}",
            )
            return _INVALID
        out = [self.point.parse(v, f"{key}[{i}]", report) for i, v in enumerate(value)]
        return _INVALID if any(v is _INVALID for v in out) else tuple(out)

    def dump(self, value: Any) -> Any:
        return value if isinstance(value, str) else [list(p) for p in value]


def _meta(check: Any) -> dict[str, Any]:
    """Field metadata: the field is the TOML key of the same name, checked by ``check``."""
    return {"check": check}
