"""Scenario files: TOML in, frozen dataclasses out, validated strictly.

A scenario file describes one mission of the paper's simulation study (Wehbe & Williams,
"Probabilistically Resilient Multi-Robot Informative Path Planning", section V): the world and its
obstacles, the team and its compromised robots, the unknown field, the robots' initial knowledge,
the planner (areas, subareas, meeting selection), the consensus rule, the motion and localisation
models, the radio and the recording. Every table and every key is optional; the defaults (listed
in each dataclass's docstring) give the paper's 25 m x 25 m world of 625 one-metre cells, three
areas of ten subareas, four robots, one attacker and resilient (W-MSR) consensus.

Loading is strict. Unknown keys (with a "did you mean" suggestion), wrong types (an integer is
accepted where a float is expected; a boolean is never a number), out-of-range values and
inconsistent combinations (a start inside an obstacle, more attackers than the robustness target
tolerates, a meeting subarea too small for the team, ...) are all collected and reported together
in one :class:`ScenarioError`, each problem naming the dotted key (``radio.shadowing_std``) and
what was expected.

Units are metres, seconds, radians and decibels throughout.
"""

from __future__ import annotations

import dataclasses
import difflib
import logging
import math
import tomllib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.resilience.robustness import MAX_NODES

__all__ = [
    "AttackConfig",
    "ConsensusConfig",
    "FieldConfig",
    "KnowledgeConfig",
    "LocalizationConfig",
    "MotionConfig",
    "Obstacle",
    "PlanningConfig",
    "RadioConfig",
    "RecordingConfig",
    "Scenario",
    "ScenarioError",
    "SurveyConfig",
    "TeamConfig",
    "WorldConfig",
    "list_scenarios",
    "load_scenario",
    "parse_scenario",
    "scenario_to_dict",
    "with_overrides",
]

log = logging.getLogger(__name__)

Point = tuple[float, float]
Report = Callable[[str, str], None]


class ScenarioError(ValueError):
    """A scenario that cannot be used, with every problem found.

    Attributes
    ----------
    problems : list of str
        One entry per problem, each ``"<dotted key>: <what is wrong and what was expected>"``.
    source : str
        The file (or ``"<string>"``) the scenario came from.
    """

    def __init__(self, problems: Iterable[str], source: str = "<string>") -> None:
        self.problems: list[str] = list(problems)
        self.source = source
        if len(self.problems) == 1:
            message = f"{source}: {self.problems[0]}"
        else:
            lines = "\n".join(f"  {p}" for p in self.problems)
            message = f"{source}: {len(self.problems)} problems:\n{lines}"
        super().__init__(message)


# --------------------------------------------------------------------------------------------
# Value checkers: each parses one raw TOML value, reports problems and returns the converted
# value (or _INVALID), and dumps a converted value back to TOML-compatible data.

_INVALID: Any = object()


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
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, Mapping):
        return "a table"
    text = repr(list(value)) if isinstance(value, tuple) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _got(value: Any) -> str:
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


# --------------------------------------------------------------------------------------------
# The schema.


@dataclass(frozen=True, slots=True)
class Obstacle:
    """A box obstacle standing on the ground (one ``[[world.obstacles]]`` entry).

    Attributes
    ----------
    centre : (float, float)
        Centre of the footprint, metres. Required.
    half_extents : (float, float)
        Half the footprint's length and width along its own axes, metres (> 0). Required.
    height : float
        Height, metres (> 0). Default 1.0.
    yaw : float
        Rotation of the footprint about the vertical axis, radians. Default 0.0.
    """

    centre: Point = field(
        default=(0.0, 0.0), metadata=_meta(_Vector(2, _Real(), "coordinates [x, y] in metres"))
    )
    half_extents: Point = field(
        default=(0.5, 0.5),
        metadata=_meta(_Vector(2, _Real(0.0, lo_open=True), "half extents > 0 in metres")),
    )
    height: float = field(default=1.0, metadata=_meta(_Real(0.0, lo_open=True)))
    yaw: float = field(default=0.0, metadata=_meta(_Real()))

    def to_box(self) -> Any:
        """The :class:`sim.world.Box` with this footprint."""
        from rmipp.sim.physics.world import Box

        return Box(self.centre, self.half_extents, self.height, self.yaw)


_REQUIRED_OBSTACLE_KEYS = ("centre", "half_extents")


class _Obstacles:
    """An array of obstacle tables."""

    def parse(self, value: Any, key: str, report: Report) -> Any:
        if not isinstance(value, list | tuple):
            report(key, f"expected an array of tables ([[world.obstacles]]), {_got(value)}")
            return _INVALID
        out = []
        for i, raw in enumerate(value):
            where = f"{key}[{i}]"
            if not isinstance(raw, Mapping):
                report(where, f"expected a table with centre and half_extents, {_got(raw)}")
                out.append(_INVALID)
                continue
            missing = [k for k in _REQUIRED_OBSTACLE_KEYS if k not in raw]
            for k in missing:
                report(f"{where}.{k}", "missing: every obstacle needs centre and half_extents")
            values = _parse_fields(Obstacle, raw, where, report)
            if missing or len(values) != len(dataclasses.fields(Obstacle)):
                out.append(_INVALID)
            else:
                out.append(Obstacle(**values))
        return _INVALID if any(o is _INVALID for o in out) else tuple(out)

    def dump(self, value: Any) -> Any:
        return [_dump_fields(o) for o in value]


@dataclass(frozen=True, slots=True)
class WorldConfig:
    """The ``[world]`` table: the rectangle ``[0, width] x [0, height]`` and its obstacles.

    Attributes
    ----------
    size : (float, float)
        Width (x) and height (y), metres. Default (25, 25): with 1 m cells the paper's 625
        sensing locations. Each must be a whole number of cells.
    cell_size : float
        Side of a square grid cell, metres (> 0). Default 1.0.
    clearance : float
        Margin around obstacles for the occupancy mask, metres (>= 0). Default 0.5: the
        robot's half-diagonal (0.31 m) plus its typical localisation error (about 0.2 m), so
        that physics robots following grid paths do not scrape obstacle corners. A cell is
        blocked when its centre is within this distance of a box.
    obstacles : tuple of Obstacle
        Boxes (``[[world.obstacles]]``). Default none.
    """

    size: Point = field(
        default=(25.0, 25.0),
        metadata=_meta(_Vector(2, _Real(0.0, lo_open=True), "lengths > 0 in metres")),
    )
    cell_size: float = field(default=1.0, metadata=_meta(_Real(0.0, lo_open=True)))
    clearance: float = field(default=0.5, metadata=_meta(_Real(0.0)))
    obstacles: tuple[Obstacle, ...] = field(default=(), metadata=_meta(_Obstacles()))

    @property
    def grid_size(self) -> tuple[int, int]:
        """``(nx, ny)``: the number of cells along x and along y (the Grid's shape is
        ``(ny, nx)``)."""
        return (
            round(self.size[0] / self.cell_size),
            round(self.size[1] / self.cell_size),
        )

    def boxes(self) -> list[Any]:
        """The obstacles as :class:`sim.world.Box` objects."""
        return [o.to_box() for o in self.obstacles]


@dataclass(frozen=True, slots=True)
class TeamConfig:
    """The ``[team]`` table.

    Attributes
    ----------
    n : int
        Number of robots, 2 to :data:`resilience.robustness.MAX_NODES` (20; the robustness
        checks enumerate node subsets). Default 4.
    starts : str or tuple of (float, float)
        ``"left"`` (default): spread over the free cells of the left column (column 0), one per
        equal share of the column, centred in it; or an explicit list of n ``[x, y]`` positions.
    goals : str or tuple of (float, float)
        ``"right"`` (default): spread likewise over the right column; or n explicit positions.
    speed : float
        Maximum linear speed, m/s (> 0). Default 0.5.
    start_positions, goal_positions : tuple of (float, float)
        The n resolved positions (filled by the loader; not part of the file).
    """

    n: int = field(default=4, metadata=_meta(_Int(2, MAX_NODES)))
    starts: str | tuple[Point, ...] = field(default="left", metadata=_meta(_Positions("left")))
    goals: str | tuple[Point, ...] = field(default="right", metadata=_meta(_Positions("right")))
    speed: float = field(default=0.5, metadata=_meta(_Real(0.0, lo_open=True)))
    start_positions: tuple[Point, ...] = field(default=())
    goal_positions: tuple[Point, ...] = field(default=())


@dataclass(frozen=True, slots=True)
class AttackConfig:
    """The ``[attack]`` table: the compromised robots (paper, section III-A).

    Attributes
    ----------
    robots : tuple of int
        Indices of the compromised robots (distinct, < team.n, at most consensus.F of them).
        Default (0,); may be empty.
    injection : (float, float)
        ``(a, b)``: each measurement of a compromised robot is offset by
        ``epsilon ~ U(a, b)`` (the paper's false-data injection, ``m^a = m + epsilon``).
        Default (2.0, 4.0). A single number means a fixed offset.
    behaviour : str
        ``"paper"`` (default): the compromised robot runs the consensus protocol honestly from
        hyperparameters fitted to its corrupted data. ``"stubborn"``: it keeps broadcasting a
        fixed value. ``"byzantine"``: it sends different arbitrary values to different
        neighbours (LeBlanc 2013). The last two are consensus-level behaviours of
        :mod:`resilience.consensus`.
    stubborn_value : (float, float) or None
        ``(signal, length)`` broadcast by a stubborn attacker. Default None: its own initial
        estimate. Ignored unless behaviour is ``"stubborn"``.
    byzantine_factors : (float, float)
        ``(low, high)``: a Byzantine attacker sends ``low`` or ``high`` times its own
        ``(signal, length)`` estimate, each receiver getting one or the other at random
        (:class:`resilience.consensus.ByzantineAttacker`). Default (0.25, 4.0). Ignored unless
        behaviour is ``"byzantine"``.
    """

    robots: tuple[int, ...] = field(default=(0,), metadata=_meta(_Indices()))
    injection: tuple[float, float] = field(default=(2.0, 4.0), metadata=_meta(_Range(_Real())))
    behaviour: str = field(
        default="paper", metadata=_meta(_Choice("paper", "stubborn", "byzantine"))
    )
    stubborn_value: tuple[float, float] | None = field(
        default=None,
        metadata=_meta(
            _Optional(_Vector(2, _Real(0.0, lo_open=True), "numbers > 0 [signal, length]"))
        ),
    )
    byzantine_factors: tuple[float, float] = field(
        default=(0.25, 4.0),
        metadata=_meta(_Vector(2, _Real(0.0, lo_open=True), "factors > 0 [low, high]")),
    )


@dataclass(frozen=True, slots=True)
class FieldConfig:
    """The ``[field]`` table: the ground-truth field, a GP sample (paper eq. 3).

    Attributes
    ----------
    signal : (float, float)
        Range ``(low, high)`` of the signal scale s_k drawn uniformly per seed (> 0). A single
        number fixes it. Default (0.5, 1.5).
    length : (float, float)
        Range of the length scale l_k, metres (> 0). Default (2.0, 5.0).
    noise : float
        Standard deviation of the sensor noise (>= 0). Default 0.05.
    features : int
        Number of random Fourier features of the field sample (>= 1). Default 3000.
    """

    signal: tuple[float, float] = field(
        default=(0.5, 1.5), metadata=_meta(_Range(_Real(0.0, lo_open=True)))
    )
    length: tuple[float, float] = field(
        default=(2.0, 5.0), metadata=_meta(_Range(_Real(0.0, lo_open=True)))
    )
    noise: float = field(default=0.05, metadata=_meta(_Real(0.0)))
    features: int = field(default=3000, metadata=_meta(_Int(1)))

    def draw(self, rng: np.random.Generator) -> tuple[float, float]:
        """Draw ``(signal, length)`` uniformly from the configured ranges."""
        return (_draw(self.signal, rng), _draw(self.length, rng))


def _draw(interval: tuple[float, float], rng: np.random.Generator) -> float:
    lo, hi = interval
    return lo if lo == hi else float(rng.uniform(lo, hi))


@dataclass(frozen=True, slots=True)
class KnowledgeConfig:
    """The ``[knowledge]`` table: what the robots know before they move.

    The paper gives the robots "random initial knowledge about the environment" (section V):
    here a number of noisy measurements at random free cells, shared by all robots, and an
    initial hyperparameter guess.

    Attributes
    ----------
    pilot_measurements : int
        Random initial measurements (>= 0, at most the number of free cells). Default 15.
    prior_signal, prior_length, prior_noise : float
        Initial guess of s_k, l_k (metres) and the noise standard deviation (all > 0).
        Defaults 1.0, 3.0, 0.1.
    fit_restarts : int
        Random restarts of the hyperparameter fit (>= 0). Default 2.
    fit_noise : bool
        Also fit the noise level (otherwise it stays at prior_noise). Default false.
    """

    pilot_measurements: int = field(default=15, metadata=_meta(_Int(0)))
    prior_signal: float = field(default=1.0, metadata=_meta(_Real(0.0, lo_open=True)))
    prior_length: float = field(default=3.0, metadata=_meta(_Real(0.0, lo_open=True)))
    prior_noise: float = field(default=0.1, metadata=_meta(_Real(0.0, lo_open=True)))
    fit_restarts: int = field(default=2, metadata=_meta(_Int(0)))
    fit_noise: bool = field(default=False, metadata=_meta(_Bool()))


@dataclass(frozen=True, slots=True)
class PlanningConfig:
    """The ``[planning]`` table (paper, section IV and Algorithm 1).

    Attributes
    ----------
    areas : int
        m, the number of areas the world is cut into along x (>= 1, at most the number of cell
        columns). Default 3.
    subareas : int
        f, the number of candidate meeting subareas per area (>= 1). Every subarea of an area
        that ends in a meeting (all but the last) must hold at least team.n free cells.
        Default 10.
    alpha : float
        Edge-cost inflation of the path planner (>= 1). Default 2.0.
    budget : float
        Travel budget gamma per area, metres; 0 or inf (or omitting it) means unlimited, stored
        as ``math.inf``. Default unlimited.
    meeting_samples : int
        K, robot placements sampled per subarea to estimate its probability of robustness
        (>= 1). Default 10.
    probability_method : str
        ``"auto"`` (default), ``"exact"`` (BDD) or ``"monte_carlo"``.
    probability_samples : int
        Monte Carlo samples for the probability of robustness (>= 1). Default 20000.
    meeting_search : str
        ``"exhaustive"`` (default): every placement of every subarea gets the full budget;
        ``"adaptive"``: the subareas race, the expected rounds are sampled to a tolerance
        (planning.meeting_search).
    """

    areas: int = field(default=3, metadata=_meta(_Int(1)))
    subareas: int = field(default=10, metadata=_meta(_Int(1)))
    alpha: float = field(default=2.0, metadata=_meta(_Real(1.0)))
    budget: float = field(default=math.inf, metadata=_meta(_Budget()))
    meeting_samples: int = field(default=10, metadata=_meta(_Int(1)))
    probability_method: str = field(
        default="auto", metadata=_meta(_Choice("auto", "exact", "monte_carlo"))
    )
    probability_samples: int = field(default=20000, metadata=_meta(_Int(1)))
    meeting_search: str = field(
        default="exhaustive", metadata=_meta(_Choice("exhaustive", "adaptive"))
    )


@dataclass(frozen=True, slots=True)
class ConsensusConfig:
    """The ``[consensus]`` table: the information exchange at a meeting.

    Attributes
    ----------
    rule : str
        ``"wmsr"`` (default): W-MSR resilient consensus (LeBlanc 2013), the paper's R;
        ``"linear"``: linear consensus (paper eq. 6), the non-resilient baseline NR.
    F : int
        Number of attackers the team must tolerate (F-total model, >= 0). Meetings aim for
        (F+1, F+1)-robust communication, which needs team.n >= 2F + 1. Default 1.
    max_rounds : int
        Cap on communication rounds at a meeting while waiting for the union of the realised
        graphs to be robust (Saldana 2017), >= 1. Default 30.
    iterations : int
        Consensus iterations once the union is robust (>= 1). Default 50.
    window : int
        Sliding window T of the time-varying W-MSR (Saldana 2017), >= 0; 0 (default) uses the
        number of rounds that were needed.
    tolerance : float
        Spread below which consensus counts as converged (> 0). Default 1e-4.
    """

    rule: str = field(default="wmsr", metadata=_meta(_Choice("wmsr", "linear")))
    F: int = field(default=1, metadata=_meta(_Int(0)))
    max_rounds: int = field(default=30, metadata=_meta(_Int(1)))
    iterations: int = field(default=50, metadata=_meta(_Int(1)))
    window: int = field(default=0, metadata=_meta(_Int(0)))
    tolerance: float = field(default=1e-4, metadata=_meta(_Real(0.0, lo_open=True)))


@dataclass(frozen=True, slots=True)
class MotionConfig:
    """The ``[motion]`` table: robots, controller and motion noise.

    Attributes
    ----------
    backend : str
        ``"physics"`` (default, PyBullet) or ``"kinematic"`` (integrated unicycle model).
    noise_scale : float
        The one motion-noise knob (>= 0): multiplies odometry_alpha and wheel_slip. 0 gives
        noiseless motion. Default 1.0.
    odometry_alpha : (float, float, float, float)
        Odometry motion-model noise parameters alpha_1..alpha_4 (Thrun, Burgard & Fox 2005,
        Table 5.6), each >= 0. Default (0.02, 0.005, 0.02, 0.005).
    wheel_slip : float
        Fraction of wheel rotation lost to slip, in [0, 1). Default 0.0.
    lookahead : float
        Pure-pursuit lookahead distance (Coulter 1992), metres (> 0). Default 0.6.
    max_turn_rate : float
        Maximum yaw rate, rad/s (> 0). Default 1.5.
    arrival_tolerance : float
        Distance at which a waypoint counts as reached, metres (> 0). Default 0.25.
    control_rate : float
        Controller frequency, Hz (> 0, at most 1 / time_step). Default 20.
    time_step : float
        Physics time step, seconds (> 0). Default 1/240.
    max_area_time : float
        Simulated seconds allowed per area before the robots time out (> 0). Default 600.
    """

    backend: str = field(default="physics", metadata=_meta(_Choice("physics", "kinematic")))
    noise_scale: float = field(default=1.0, metadata=_meta(_Real(0.0)))
    odometry_alpha: tuple[float, float, float, float] = field(
        default=(0.02, 0.005, 0.02, 0.005), metadata=_meta(_Vector(4, _Real(0.0), "numbers >= 0"))
    )
    wheel_slip: float = field(default=0.0, metadata=_meta(_Real(0.0, 1.0, hi_open=True)))
    lookahead: float = field(default=0.6, metadata=_meta(_Real(0.0, lo_open=True)))
    max_turn_rate: float = field(default=1.5, metadata=_meta(_Real(0.0, lo_open=True)))
    arrival_tolerance: float = field(default=0.25, metadata=_meta(_Real(0.0, lo_open=True)))
    control_rate: float = field(default=20.0, metadata=_meta(_Real(0.0, lo_open=True)))
    time_step: float = field(default=1.0 / 240.0, metadata=_meta(_Real(0.0, lo_open=True)))
    max_area_time: float = field(default=600.0, metadata=_meta(_Real(0.0, lo_open=True)))


@dataclass(frozen=True, slots=True)
class LocalizationConfig:
    """The ``[localization]`` table: the robots' pose estimate.

    Attributes
    ----------
    kind : str
        ``"ekf"`` (default), ``"ukf"`` or ``"odometry"`` (dead reckoning, no fixes).
    fix_rate : float
        Rate of absolute position fixes, Hz (>= 0; 0 = none). Default 1.0.
    fix_std : float
        Standard deviation of a position fix, metres (> 0). Default 0.2.
    """

    kind: str = field(default="ekf", metadata=_meta(_Choice("ekf", "ukf", "odometry")))
    fix_rate: float = field(default=1.0, metadata=_meta(_Real(0.0)))
    fix_std: float = field(default=0.2, metadata=_meta(_Real(0.0, lo_open=True)))


@dataclass(frozen=True, slots=True)
class RadioConfig:
    """The ``[radio]`` table: the multi-wall log-distance model (COST 231).

    Received power at distance d through w obstacles:
    ``tx_power - path_loss_d0 - 10 exponent log10(d / d0) - w wall_loss + X``,
    ``X ~ N(0, shadowing_std^2)``; a packet gets through when it is at least ``sensitivity``.
    The defaults (those of :class:`sim.comms.RadioModel`) give a link probability of 0.99 at
    5 m, 0.5 at 10 m, 0.09 at 15 m and 0.01 at 20 m in free space; each obstacle in the way
    costs 6 dB.

    Attributes
    ----------
    tx_power : float
        Transmit power, dBm. Default 0.
    path_loss_d0 : float
        Path loss at the reference distance, dB. Default 40.
    d0 : float
        Reference distance, metres (> 0). Default 1.
    exponent : float
        Path-loss exponent (> 0). Default 3.0.
    wall_loss : float
        Loss per obstacle crossed, dB (>= 0). Default 6.
    shadowing_std : float
        Log-normal shadowing standard deviation, dB (>= 0). Default 4.
    sensitivity : float
        Receiver sensitivity, dBm (at most tx_power - path_loss_d0). Default -70.
    """

    tx_power: float = field(default=0.0, metadata=_meta(_Real()))
    path_loss_d0: float = field(default=40.0, metadata=_meta(_Real()))
    d0: float = field(default=1.0, metadata=_meta(_Real(0.0, lo_open=True)))
    exponent: float = field(default=3.0, metadata=_meta(_Real(0.0, lo_open=True)))
    wall_loss: float = field(default=6.0, metadata=_meta(_Real(0.0)))
    shadowing_std: float = field(default=4.0, metadata=_meta(_Real(0.0)))
    sensitivity: float = field(default=-70.0, metadata=_meta(_Real()))


@dataclass(frozen=True, slots=True)
class SurveyConfig:
    """The ``[survey]`` table: the pre-mission survey that trains the communication GPs.

    Attributes
    ----------
    pilot_samples : int
        Partner locations sampled per location (>= 1). Default 40.
    pings : int
        Packets sent per sampled pair (>= 1). Default 8.
    cache : bool
        Reuse a survey computed earlier for the same world and radio. Default true.
    """

    pilot_samples: int = field(default=40, metadata=_meta(_Int(1)))
    pings: int = field(default=8, metadata=_meta(_Int(1)))
    cache: bool = field(default=True, metadata=_meta(_Bool()))


@dataclass(frozen=True, slots=True)
class RecordingConfig:
    """The ``[recording]`` table: what the rerun recording holds.

    Attributes
    ----------
    enabled : bool
        Write a recording. Default true.
    pose_rate : float
        Rate at which poses are logged, Hz (> 0). Default 5.
    maps_every_area : bool
        Log the robots' GP maps at the end of every area. Default true.
    map_resolution : float
        Spacing of the logged map images, metres (> 0). Default 0.5.
    """

    enabled: bool = field(default=True, metadata=_meta(_Bool()))
    pose_rate: float = field(default=5.0, metadata=_meta(_Real(0.0, lo_open=True)))
    maps_every_area: bool = field(default=True, metadata=_meta(_Bool()))
    map_resolution: float = field(default=0.5, metadata=_meta(_Real(0.0, lo_open=True)))


#: The top-level tables, in file order, with their dataclasses.
_TABLES: dict[str, type] = {
    "world": WorldConfig,
    "team": TeamConfig,
    "attack": AttackConfig,
    "field": FieldConfig,
    "knowledge": KnowledgeConfig,
    "planning": PlanningConfig,
    "consensus": ConsensusConfig,
    "motion": MotionConfig,
    "localization": LocalizationConfig,
    "radio": RadioConfig,
    "survey": SurveyConfig,
    "recording": RecordingConfig,
}

_TOP_KEYS: dict[str, Any] = {"name": _Text(), "description": _Text(), "seed": _Int(0)}


@dataclass(frozen=True, slots=True)
class Scenario:
    """A complete, validated scenario.

    Attributes
    ----------
    name : str
        Default: the file's stem.
    description : str
        Free text. Default empty.
    seed : int
        Base seed (>= 0) of every random stream of the mission. Default 0.
    world, team, attack, field, knowledge, planning, consensus, motion, localization, radio,
    survey, recording
        One dataclass per table (see each).
    source : str
        The file the scenario came from (not compared, not written back).
    """

    name: str = "scenario"
    description: str = ""
    seed: int = 0
    world: WorldConfig = dataclasses.field(default_factory=WorldConfig)
    team: TeamConfig = dataclasses.field(default_factory=TeamConfig)
    attack: AttackConfig = dataclasses.field(default_factory=AttackConfig)
    field: FieldConfig = dataclasses.field(default_factory=FieldConfig)
    knowledge: KnowledgeConfig = dataclasses.field(default_factory=KnowledgeConfig)
    planning: PlanningConfig = dataclasses.field(default_factory=PlanningConfig)
    consensus: ConsensusConfig = dataclasses.field(default_factory=ConsensusConfig)
    motion: MotionConfig = dataclasses.field(default_factory=MotionConfig)
    localization: LocalizationConfig = dataclasses.field(default_factory=LocalizationConfig)
    radio: RadioConfig = dataclasses.field(default_factory=RadioConfig)
    survey: SurveyConfig = dataclasses.field(default_factory=SurveyConfig)
    recording: RecordingConfig = dataclasses.field(default_factory=RecordingConfig)
    source: str = dataclasses.field(default="<string>", compare=False)

    @property
    def attackers(self) -> tuple[int, ...]:
        """Indices of the compromised robots."""
        return self.attack.robots

    @property
    def robustness(self) -> tuple[int, int]:
        """The meeting target ``(F + 1, F + 1)`` (LeBlanc 2013, Thm. 6)."""
        f = self.consensus.F
        return (f + 1, f + 1)

    def cell_centres(self) -> NDArray[np.float64]:
        """``(ny, nx, 2)`` array of cell centres; cell (row j, column i) spans
        ``[i c, (i+1) c] x [j c, (j+1) c]``."""
        return _cell_centres(self.world)

    def blocked(self) -> NDArray[np.bool_]:
        """``(ny, nx)`` occupancy: True where a cell centre is within clearance of a box."""
        return _blocked(self.world)

    def grid(self) -> Any:
        """The :class:`planning.grid.Grid` of the world, obstacles rasterised with clearance."""
        return _grid(self.world)


# --------------------------------------------------------------------------------------------
# Parsing.


def _checked_fields(cls: type) -> list[dataclasses.Field[Any]]:
    return [f for f in dataclasses.fields(cls) if "check" in f.metadata]


def _all_dotted_keys() -> list[str]:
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


# --------------------------------------------------------------------------------------------
# Checks across keys.


def _cell_centres(world: WorldConfig) -> NDArray[np.float64]:
    nx, ny = world.grid_size
    c = world.cell_size
    xs = (np.arange(nx) + 0.5) * c
    ys = (np.arange(ny) + 0.5) * c
    gx, gy = np.meshgrid(xs, ys)  # (ny, nx)
    return np.stack([gx, gy], axis=-1)


def _points_blocked(
    points: NDArray[np.float64], obstacles: Iterable[Obstacle], clearance: float
) -> NDArray[np.bool_]:
    """Points (..., 2) inside, or within ``clearance`` of, an obstacle footprint."""
    from rmipp.sim.physics.world import obstacle_mask

    flat = np.asarray(points, dtype=float).reshape(-1, 2)
    boxes = [o.to_box() for o in obstacles]
    return obstacle_mask(flat, boxes, clearance).reshape(np.shape(points)[:-1])


def _blocked(world: WorldConfig) -> NDArray[np.bool_]:
    return _points_blocked(_cell_centres(world), world.obstacles, world.clearance)


def _grid(world: WorldConfig, blocked: NDArray[np.bool_] | None = None) -> Any:
    from rmipp.planning.grid import Grid

    nx, ny = world.grid_size
    mask = _blocked(world) if blocked is None else blocked
    return Grid(nx, ny, world.cell_size, (0.0, 0.0), mask)


def _spread(free_rows: NDArray[np.intp], n: int) -> list[int]:
    """n of the free rows, one from the middle of each of n equal shares."""
    m = len(free_rows)
    return [int(free_rows[min(m - 1, int((k + 0.5) * m / n))]) for k in range(n)]


def _whole_cells(length: float, cell: float) -> bool:
    ratio = length / cell
    return round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio)


def _cross_check(tables: dict[str, dict[str, Any]], report: Report) -> dict[str, Any]:
    """Checks that involve several keys; returns the derived team fields."""
    world, team, attack = tables["world"], tables["team"], tables["attack"]
    planning, consensus = tables["planning"], tables["consensus"]
    derived: dict[str, Any] = {}

    n = team.get("n")
    f_total = consensus.get("F")
    if n is not None and f_total is not None and n < 2 * f_total + 1:
        report(
            "consensus.F",
            f"F = {f_total} is too large for a team of team.n = {n}: (F+1, F+1)-robustness "
            f"needs r = {f_total + 1} in-neighbours from outside any set, which a graph on n "
            f"nodes can only give when n >= 2F + 1 = {2 * f_total + 1}",
        )
    if "robots" in attack and n is not None:
        for i, r in enumerate(attack["robots"]):
            if r >= n:
                report(
                    f"attack.robots[{i}]",
                    f"robot index {r} is out of range for team.n = {n} (expected 0..{n - 1})",
                )
    if "robots" in attack and f_total is not None and len(attack["robots"]) > f_total:
        report(
            "attack.robots",
            f"{len(attack['robots'])} attackers but consensus.F = {f_total}: W-MSR with "
            f"(F+1, F+1)-robust meetings tolerates at most F attackers; raise consensus.F or "
            f"remove attackers",
        )

    motion = tables["motion"]
    if (
        "control_rate" in motion
        and "time_step" in motion
        and 1.0 / motion["control_rate"] < motion["time_step"] * (1 - 1e-9)
    ):
        report(
            "motion.control_rate",
            f"control period 1/{_num(motion['control_rate'])} s is shorter than "
            f"motion.time_step = {_num(motion['time_step'])} s; expected control_rate <= "
            f"{_num(1.0 / motion['time_step'])} Hz",
        )
    radio = tables["radio"]
    if all(k in radio for k in ("tx_power", "path_loss_d0", "sensitivity")):
        margin = radio["tx_power"] - radio["path_loss_d0"] - radio["sensitivity"]
        if margin < 0:
            report(
                "radio.sensitivity",
                f"no link can form even at radio.d0: tx_power - path_loss_d0 = "
                f"{_num(radio['tx_power'] - radio['path_loss_d0'])} dBm is below the "
                f"sensitivity {_num(radio['sensitivity'])} dBm",
            )

    if not all(k in world for k in ("size", "cell_size", "clearance", "obstacles")):
        return derived
    width, height = world["size"]
    cell = world["cell_size"]
    grid_ok = True
    for axis, length in (("width", width), ("height", height)):
        if not _whole_cells(length, cell):
            report(
                "world.size",
                f"{axis} {_num(length)} m is not a whole number (>= 1) of cells of "
                f"world.cell_size = {_num(cell)} m",
            )
            grid_ok = False
    for i, box in enumerate(world["obstacles"]):
        corners = box.to_box().corners()
        if (
            corners[:, 0].max() <= 0
            or corners[:, 0].min() >= width
            or corners[:, 1].max() <= 0
            or corners[:, 1].min() >= height
        ):
            report(
                f"world.obstacles[{i}]", f"lies entirely outside the {width:g} x {height:g} m world"
            )
    if not grid_ok:
        return derived
    wc = WorldConfig(**world)
    blocked = _blocked(wc)
    nx = wc.grid_size[0]
    if blocked.all():
        report("world.obstacles", "every cell is blocked; expected some free space")
        return derived

    if n is not None:
        for key, column, name in (("starts", 0, "left"), ("goals", nx - 1, "right")):
            if key not in team:
                continue
            spec = team[key]
            if isinstance(spec, str):
                free_rows = np.flatnonzero(~blocked[:, column])
                if len(free_rows) < n:
                    report(
                        f"team.{key}",
                        f"{spec!r} needs team.n = {n} free cells in the {name} column, only "
                        f"{len(free_rows)} are free",
                    )
                    continue
                centres = _cell_centres(wc)
                rows = _spread(free_rows, n)
                derived[f"{key[:-1]}_positions"] = tuple(
                    (float(centres[j, column, 0]), float(centres[j, column, 1])) for j in rows
                )
            elif _check_positions(spec, f"team.{key}", n, wc, blocked, report):
                derived[f"{key[:-1]}_positions"] = tuple(spec)

    if "areas" in planning and planning["areas"] > nx:
        report(
            "planning.areas",
            f"{planning['areas']} areas cannot be cut from {nx} cell columns; expected at most "
            f"{nx}",
        )
    elif n is not None and "areas" in planning and "subareas" in planning:
        _check_subareas(wc, blocked, planning["areas"], planning["subareas"], n, report)

    if {"start_positions", "goal_positions"} <= derived.keys():
        _check_connected(wc, blocked, derived, report)

    knowledge = tables["knowledge"]
    free = int((~blocked).sum())
    if "pilot_measurements" in knowledge and knowledge["pilot_measurements"] > free:
        report(
            "knowledge.pilot_measurements",
            f"{knowledge['pilot_measurements']} measurements at distinct cells but only {free} "
            "cells are free",
        )
    return derived


def _cell_of(point: Point, world: WorldConfig) -> tuple[int, int]:
    nx, ny = world.grid_size
    i = min(nx - 1, int(point[0] // world.cell_size))
    j = min(ny - 1, int(point[1] // world.cell_size))
    return (j, i)


def _check_positions(
    points: tuple[Point, ...],
    key: str,
    n: int,
    world: WorldConfig,
    blocked: NDArray[np.bool_],
    report: Report,
) -> bool:
    ok = True
    if len(points) != n:
        report(key, f"expected team.n = {n} positions, got {len(points)}")
        ok = False
    width, height = world.size
    seen: dict[tuple[int, int], int] = {}
    for k, p in enumerate(points):
        where = f"{key}[{k}]"
        if not (0.0 <= p[0] <= width and 0.0 <= p[1] <= height):
            report(
                where,
                f"position [{_num(p[0])}, {_num(p[1])}] is outside the world "
                f"[0, {_num(width)}] x [0, {_num(height)}]",
            )
            ok = False
            continue
        inside = _points_blocked(np.asarray([p]), world.obstacles, world.clearance)[0]
        cell = _cell_of(p, world)
        if inside or blocked[cell]:
            report(
                where,
                f"position [{_num(p[0])}, {_num(p[1])}] is inside an obstacle (or within "
                f"world.clearance = {_num(world.clearance)} m of one, or in a blocked cell)",
            )
            ok = False
        elif cell in seen:
            report(where, f"position shares a grid cell with {key}[{seen[cell]}]")
            ok = False
        else:
            seen[cell] = k
    return ok


def _area_columns(nx: int, m: int) -> list[range]:
    """Columns of each of m near-equal areas, left to right."""
    edges = [round(k * nx / m) for k in range(m + 1)]
    return [range(edges[k], edges[k + 1]) for k in range(m)]


def _check_subareas(
    world: WorldConfig,
    blocked: NDArray[np.bool_],
    m: int,
    f: int,
    n: int,
    report: Report,
) -> None:
    """Every meeting area (all areas but the last) needs a subarea that can hold n robots.

    A subarea with fewer than n free cells is never chosen for a meeting (planning.meetings
    marks it infeasible); an area none of whose subareas can hold the team cannot meet at all.
    """
    grid = _grid(world, blocked)
    for area in range(m - 1):
        try:
            blocks = grid.subareas(area, f, m=m, free_only=True)
        except ValueError as exc:
            report("planning.subareas", f"area {area}: {exc}; expected fewer subareas")
            return
        largest = max(len(cells) for cells in blocks)
        if largest < n:
            report(
                "planning.subareas",
                f"no subarea of area {area} can hold team.n = {n} robots (the largest has "
                f"{largest} free cells): the team cannot meet there (use fewer subareas or "
                f"move the obstacles)",
            )


def _check_connected(
    world: WorldConfig,
    blocked: NDArray[np.bool_],
    derived: dict[str, Any],
    report: Report,
) -> None:
    """Every goal must be reachable from every start in the grid's motion graph."""
    grid = _grid(world, blocked)
    starts = grid.index_of(np.asarray(derived["start_positions"]))
    goals = grid.index_of(np.asarray(derived["goal_positions"]))
    for k, cell in enumerate(starts):
        reach = grid.reachable([int(cell)])
        unreachable = [g for g, goal in enumerate(goals) if not reach[goal]]
        if unreachable:
            report(
                "world.obstacles",
                f"the obstacles cut the free space into pieces: no path from start {k} to "
                f"goal(s) {unreachable}; expected a connected grid (leave a gap)",
            )
            return
