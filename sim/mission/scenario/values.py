"""The value types of the scenario keys, as pydantic v2 annotated types.

Each function returns an ``Annotated`` type: pydantic's own constraints (strict scalars: a
boolean is never a number and a number never a boolean, finite floats, bounds, literals, fixed
tuples) and an :class:`Expect`, the words the problem lines use for what the key expects
(:mod:`.formatting`). A table declares a key as ``name: type = default``::

    pilot_samples: integer(1) = 40          # an integer >= 1
    wheel_slip: real(0.0, 1.0, hi_open=True) = 0.0
    backend: choice("physics", "kinematic") = "physics"

The few checks pydantic has no constraint for (distinct indices, ``low <= high``, a safe file
name) raise :class:`pydantic_core.PydanticCustomError` of type :data:`PROBLEM`, whose message is
the whole problem line after the key.
"""

import dataclasses
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from annotated_types import Ge, Gt, Le, Lt, MinLen
from pydantic import (
    AfterValidator,
    AllowInfNan,
    ConfigDict,
    Discriminator,
    PlainSerializer,
    Strict,
    Tag,
)
from pydantic.dataclasses import dataclass as pydantic_dataclass
from pydantic_core import PydanticCustomError

Point = tuple[float, float]

#: The error type of a problem whose message is complete (the formatter prints it as it is).
PROBLEM = "scenario"

#: Every table: unknown keys are errors; the objects are frozen (and hashable).
CONFIG = ConfigDict(extra="forbid", defer_build=True)


def derived(default: Any, *, compare: bool = True) -> Any:
    """A field that the loader fills (or that records where the scenario came from): not a key
    of the file, never written back."""
    return dataclasses.field(default=default, compare=compare, metadata={"derived": True})


def file_keys(cls: type) -> list[str]:
    """The keys a file may set in a table of class ``cls``: its fields but the derived ones."""
    return [f.name for f in dataclasses.fields(cls) if not f.metadata.get("derived")]


def table(cls: type) -> Any:
    """A frozen pydantic dataclass with slots and :data:`CONFIG`: one table of the file."""
    return pydantic_dataclass(frozen=True, slots=True, config=CONFIG)(cls)


@dataclass(frozen=True)
class Expect:
    """What a key expects, in the words of the problem lines.

    Attributes
    ----------
    text : str
        ``"a number >= 0"``: problem lines read ``expected <text>, got ...``.
    typed : bool
        Name the type of an out-of-range value too (``got float -1.0``), not only of a value of
        the wrong type.
    missing : str
        For a table: the line of a required key that is absent.
    options : tuple of str
        For a choice: the options a "did you mean" hint is drawn from.
    """

    text: str
    typed: bool = False
    missing: str = ""
    options: tuple[str, ...] = ()


def problem(message: str) -> PydanticCustomError:
    """An error whose message is the complete problem (after ``key: ``)."""
    return PydanticCustomError(PROBLEM, message.replace("{", "{{").replace("}", "}}"))


def number(x: float) -> str:
    """A number as the problem lines show it (``0.5``, ``1e-05``)."""
    return f"{x:g}"


def real(
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> Any:
    """A finite float (an integer is accepted, a boolean is not) inside an optional interval."""
    bounds: list[Any] = []
    if lo is not None:
        bounds.append(Gt(lo) if lo_open else Ge(lo))
    if hi is not None:
        bounds.append(Lt(hi) if hi_open else Le(hi))
    if lo is not None and hi is not None:
        text = (f"a number in {'(' if lo_open else '['}{number(lo)}, {number(hi)}"
                f"{')' if hi_open else ']'}")
    elif lo is not None:
        text = f"a number {'>' if lo_open else '>='} {number(lo)}"
    elif hi is not None:
        text = f"a number {'<' if hi_open else '<='} {number(hi)}"
    else:
        text = "a finite number"
    return Annotated[float, Strict(), AllowInfNan(False), *bounds, Expect(text)]


def integer(lo: int | None = None, hi: int | None = None) -> Any:
    """An integer (not a boolean, not a float) inside an optional interval."""
    bounds = [*([Ge(lo)] if lo is not None else []), *([Le(hi)] if hi is not None else [])]
    if lo is not None and hi is not None:
        text = f"an integer in [{lo}, {hi}]"
    elif lo is not None:
        text = f"an integer >= {lo}"
    else:
        text = "an integer"
    return Annotated[int, Strict(), *bounds, Expect(text)]


boolean = Annotated[bool, Strict(), Expect("true or false")]
free_text = Annotated[str, Strict(), Expect("a string")]


def choice(*options: str) -> Any:
    """One of a few strings (a near miss gets a "did you mean" hint)."""
    expect = Expect("one of " + ", ".join(repr(o) for o in options), options=options)
    return Annotated[Literal[options], expect]


def vector(length: int, element: Any, what: str = "numbers") -> Any:
    """A fixed-length array of ``element``; stored as a tuple."""
    return Annotated[tuple[(element,) * length], Expect(f"an array of {length} {what}")]


def optional(inner: Any) -> Any:
    """``inner`` or absent (stored as None, omitted when written back)."""
    return inner | None


#: The characters of a scenario name: it names files (``runs/<name>-<seed>.rrd``).
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}")


def safe_name(value: str) -> str:
    """``value`` made into a valid scenario name: unsafe characters become ``_``."""
    name = re.sub(r"[^A-Za-z0-9_.+-]", "_", value)[:100].replace("..", "__")
    if not name or not NAME_PATTERN.fullmatch(name):
        name = "_" + name[:99]
    return name


def _file_name(value: str) -> str:
    if not NAME_PATTERN.fullmatch(value) or ".." in value:
        raise problem(
            f"expected a file-name-safe name (1-100 letters, digits, '_', '.', '+', '-', not "
            f"starting with '.', '+' or '-', no '..', no '/'), got {value!r}")
    return value


#: A scenario name: used in file names, so never a path (no ``/``, no absolute name).
scenario_name = Annotated[str, Strict(), AfterValidator(_file_name), Expect("a string")]


def _tagged(tag_of: Callable[[Any], str], *members: tuple[str, Any]) -> Any:
    """A union whose member is chosen by ``tag_of(value)`` (errors name one member only)."""
    union = Annotated[members[0][1], Tag(members[0][0])]
    for tag, member in members[1:]:
        union = union | Annotated[member, Tag(tag)]
    return Annotated[union, Discriminator(tag_of)]


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _ordered(pair: tuple[float, float]) -> tuple[float, float]:
    if pair[0] > pair[1]:
        raise problem(f"expected low <= high, got [{number(pair[0])}, {number(pair[1])}]")
    return pair


def span(element: Any) -> Any:
    """A number or a ``[low, high]`` interval to draw from; stored as ``(low, high)``, written
    back as the number when ``low == high``."""
    expect = next(m for m in element.__metadata__ if isinstance(m, Expect))
    pair = Annotated[tuple[element, element], AfterValidator(_ordered),
                     Expect(f"{expect.text} or an array [low, high] of such numbers")]
    one = Annotated[element, AfterValidator(lambda x: (x, x))]
    return Annotated[
        _tagged(lambda v: "number" if _is_number(v) else "pair", ("number", one), ("pair", pair)),
        PlainSerializer(lambda v: v[0] if v[0] == v[1] else list(v)),
    ]


def _unlimited(x: float) -> float:
    return float("inf") if x == 0 else x


#: A travel budget in metres; 0 or ``inf`` means unlimited (stored as ``inf``).
travel_budget = Annotated[float, Strict(), Ge(0.0), AfterValidator(_unlimited),
                   Expect("a length >= 0 in metres (0 or inf = unlimited)", typed=True)]


def _distinct(values: tuple[int, ...]) -> tuple[int, ...]:
    if len(set(values)) != len(values):
        raise problem(f"expected distinct robot indices, got {list(values)}")
    return values


#: An array of distinct robot indices (integers >= 0); stored as a tuple.
indices = Annotated[
    tuple[Annotated[int, Strict(), Ge(0), Expect("a robot index (an integer >= 0)", typed=True)],
          ...],
    AfterValidator(_distinct), Expect("an array of robot indices"),
]


def positions(*names: str) -> Any:
    """A named placement (e.g. ``"left"``) or a non-empty array of ``[x, y]`` positions."""
    point = vector(2, real(), "coordinates [x, y] in metres")
    listed = " or ".join(repr(n) for n in names)
    points = Annotated[tuple[point, ...], MinLen(1),
                       Expect(f"{listed} or a non-empty array of [x, y] positions")]
    return _tagged(lambda v: "name" if isinstance(v, str) else "points",
                   ("name", choice(*names)), ("points", points))


def entries(cls: type, what: str, key: str) -> Any:
    """An array of tables (``[[key]]``, e.g. ``[[world.obstacles]]``), each a ``cls``."""
    needs = " and ".join(f for f, info in cls.__pydantic_fields__.items() if info.is_required())
    entry = Annotated[cls, Expect(f"a table with {needs}",
                                  missing=f"missing: every {what} needs {needs}")]
    return Annotated[tuple[entry, ...], Expect(f"an array of tables ([[{key}]])")]
