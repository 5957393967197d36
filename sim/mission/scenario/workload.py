"""Predicted computing time of a mission, from the scenario alone, before any work.

A cost, not a validity rule: :func:`~rmipp.sim.mission.scenario.load_scenario` accepts a
scenario however long it would take (it refuses only what cannot fit in memory,
:mod:`.feasibility`); ``rmipp validate`` prints the predicted time and memory of every accepted
file, and ``rmipp validate`` and ``rmipp run`` refuse a scenario predicted above a limit only
when one is asked for (``--max-hours``, or the environment variable
``RMIPP_WORK_LIMIT_HOURS``), naming the keys that feed the largest part. Three stages dominate
a mission and each has a model here, in CPU seconds, that costs O(1) to evaluate:

- the communication map (paper III-B, eq. 7;
  :meth:`rmipp.sim.physics.comms.CommunicationMap.build` and its error check): a constant (the
  shared hyperparameter fit), the ``N m`` pilot rays, each dearer by every obstacle in the
  world, the ``N^2`` random keys that draw the pilot targets, and, up to
  :data:`ON_DEMAND_ABOVE_CELLS` free cells, the dense ``N x N`` prediction (``N^3``):
  ``C0 + N m (r0 + r1 obstacles) + A N^2 [+ B N^3]``;
- the offline meeting plan (eq. 9, Algorithm 1 lines 1-8; :func:`rmipp.planning.meetings.
  select_meetings`) over ``(m - 1) f K`` placements: where a decision diagram settles a
  placement, :data:`DIAGRAM_SECONDS` by team size; with the adaptive search (the default),
  :data:`ADAPTIVE_PLACEMENT_SECONDS` by team size, scaled by the graphs a placement; the
  exhaustive search by its volume of robustness checks (``probability_samples`` graphs and
  :data:`ROUND_RUNS` simulated runs of about :data:`TYPICAL_ROUNDS` checks, each check
  ``c(n) = a + b n^2 2^n``, :func:`rmipp.resilience.robustness.is_rs_robust`);
- the online planning with its information gains (Krause et al. 2008, eq. 6;
  :func:`rmipp.planning.information.information_gains`): per robot and area, a constant and an
  ``O(N^3)`` factorisation over the prior of all N cells, or, with the local gains
  (``planning.gain_approximation``), a cost linear in N.

Calibration: ``benchmarks/measure_work.py`` measures the three stages of every shipped scenario
(one kinematic mission each, no cache, one BLAS thread; CPU seconds, which a shared machine's
load inflates much less than wall seconds) and the communication map alone of 100 x 100 and
200 x 200 m open worlds; the figures, with date, commit and load, are in
``benchmarks/data/work_stages.json``, and ``tests/sim/mission/test_scenario_workload.py`` holds
every estimate to a factor of 3 of them. The constants below were fitted to those figures
(2026-12-21, a 2-core machine at load 7-13): the communication map within 1.25x everywhere
(144 to 40,000 cells, 0 to 7 obstacles), the planning stage within 1.5x. The meeting plan
depends on the world's links, which the scenario alone does not tell (on the paper's world a
4-robot plan costs 33 times a 5-robot one: (2, 2)-robustness on 4 nodes needs nearly every
link, so the race of the subareas and the rounds take long): its tables are measured per team
size, on the shipped worlds, and hold only roughly elsewhere (the open quickstart's plan takes
a tenth of what the paper's world gives for 4 robots); the exhaustive search's formula keeps the
volumes of the first version, not measured again. Team sizes 12 to 20 come from ``benchmarks/
bench_scale.py::test_meeting_plan_large_team`` (docs/scaling.md, "Team size").
"""

import math
import os
from dataclasses import dataclass
from typing import Any

__all__ = [
    "WorkEstimate",
    "check_cost",
    "check_work",
    "comm_map_seconds",
    "estimate_work",
    "information_seconds",
    "meeting_plan_seconds",
    "work_limit",
]

# communication map: C0 + N m (r0 + r1 obstacles) + A N^2 [+ B N^3 when dense]
COMM_SECONDS = 0.05
COMM_PER_RAY = 9.0e-7
COMM_PER_RAY_OBSTACLE = 1.6e-6
COMM_PER_PAIR = 7.0e-9
COMM_PER_CUBE = 3.0e-10
#: Above this many free cells the communication map is evaluated on demand (mirrors
#: ``rmipp.sim.physics.comms.DENSE_MAX_CELLS``; a test keeps the two equal): no ``N^3`` term.
ON_DEMAND_ABOVE_CELLS = 1024
# robustness check of one graph, r = s = 2: a + b n^2 2^n seconds (2026-12-21, CPU: 0.31, 1.0,
# 6.2 and 93 us at n = 4, 6, 9 and 12; the slow test_the_check_model_against_the_clock)
CHECK_SECONDS = 4.0e-7
CHECK_PER_SUBSET = 1.6e-10
#: Runs of the expected-rounds simulation per placement of the exhaustive search
#: (resilience.rounds.expected_rounds).
ROUND_RUNS = 10_000
#: Checks per simulated run, the mean over placements (paper_n4_f1: median 1.9, mean 14.4:
#: placements in poorly connected subareas need tens to hundreds of rounds).
TYPICAL_ROUNDS = 10.0
#: Overhead of one simulated run besides its checks, seconds.
RUN_SECONDS = 5.0e-6
#: Seconds a placement where a decision diagram settles it, by team size: 4 and 5 measured on
#: the shipped quickstart, noisy_motion and walls; 2 and 3 scaled alike; 6 (a dense diagram of
#: about 676,000 nodes) from the first version.
DIAGRAM_SECONDS = {2: 0.002, 3: 0.004, 4: 0.02, 5: 0.037, 6: 12.0}
#: Uncertain links up to which ``"auto"`` builds the diagram (resilience.diagram).
AUTO_MAX_UNCERTAIN = 30
#: Seconds of the planning stage per robot and area with the exact gains: a constant, and
#: ``G N^3`` (the factorisation over the prior of the N cells).
GAIN_CALL_SECONDS = 2.0e-3
GAIN_PER_CUBE = 7.0e-11
#: Local information gains (planning.local_information): seconds per grid cell and call.
GAIN_LOCAL_PER_CELL = 2.9e-5
#: From this team size on the robustness checks use certificates
#: (``rmipp.resilience.robustness.CERTIFICATE_MIN_NODES``; a test keeps the two equal).
CERTIFICATE_MIN_NODES = 12
#: CPU seconds per placement of the adaptive plan with 4,000 graphs a placement, by team size:
#: 4 to 7 measured on the shipped scenarios (4: paper_n4_f1; 5: paper_n5_f1; 6: paper_n6_f1
#: and paper_n6_f2, their geometric mean; 7: paper_n7_f2, world_50m and world_100m, likewise),
#: 12 to 20 with certificates in the paper_n7_f2 world; log-linear in n between them, the
#: nearest below 4, extrapolated along the last two above 20.
ADAPTIVE_PLACEMENT_SECONDS = {4: 0.050, 5: 0.0015, 6: 0.0025, 7: 0.0043, 12: 0.125, 16: 0.87,
                              20: 3.95}
#: Graphs per placement of the measurements above (the plan's budget scales them).
ADAPTIVE_CALIBRATION_SAMPLES = 4000

_HOUR = 3600.0


def work_limit(max_hours: float | None = None) -> float | None:
    """The work limit in seconds that the user asked for: ``max_hours`` (``--max-hours``) if
    given, else ``RMIPP_WORK_LIMIT_HOURS`` if set; None (no limit) otherwise. Each must be a
    number > 0."""
    raw: object = max_hours
    where = "--max-hours"
    if raw is None:
        raw, where = os.environ.get("RMIPP_WORK_LIMIT_HOURS"), "RMIPP_WORK_LIMIT_HOURS"
        if raw is None or not str(raw).strip():
            return None
    try:
        value = float(raw)  # type: ignore[arg-type]
    except ValueError:
        value = math.nan
    if not value > 0 or value == math.inf:
        raise ValueError(f"{where} must be a number > 0, got {raw!r}")
    return value * _HOUR


def check_cost(n: int) -> float:
    """Seconds to check one n-robot graph for (r, s)-robustness: ``a + b n^2 2^n``."""
    return CHECK_SECONDS + CHECK_PER_SUBSET * n * n * 2.0**n


def adaptive_placement_seconds(n: int, probability_samples: int) -> float:
    """Seconds per placement of the adaptive plan: :data:`ADAPTIVE_PLACEMENT_SECONDS`
    interpolated log-linearly in n (the smallest size's below it, extrapolated along the last
    two points above), scaled by the budget of graphs a placement."""
    sizes = sorted(ADAPTIVE_PLACEMENT_SECONDS)
    n = max(n, sizes[0])
    lo = max(k for k in sizes if k <= n)
    hi = min([k for k in sizes if k > lo] or sizes[-1:])
    if hi == lo:
        lo, hi = sizes[-2], sizes[-1]
    a, b = math.log(ADAPTIVE_PLACEMENT_SECONDS[lo]), math.log(ADAPTIVE_PLACEMENT_SECONDS[hi])
    seconds = math.exp(a + (b - a) * (n - lo) / (hi - lo))
    return seconds * max(1.0, probability_samples / ADAPTIVE_CALIBRATION_SAMPLES)


def uses_diagram(n: int, method: str) -> bool:
    """Whether the meeting plan evaluates placements exactly (a decision diagram)."""
    return method == "exact" or (method == "auto" and n * (n - 1) <= AUTO_MAX_UNCERTAIN)


def meeting_plan_seconds(
    n: int, areas: int, subareas: int, meeting_samples: int, probability_samples: int,
    method: str, search: str = "exhaustive",
) -> float:
    """Predicted seconds of the offline meeting plan (see module notes): per placement, a
    diagram's cost, the adaptive search's measured cost (:func:`adaptive_placement_seconds`)
    or the exhaustive search's checks."""
    placements = max(areas - 1, 0) * subareas * meeting_samples
    if uses_diagram(n, method):
        per = DIAGRAM_SECONDS.get(n, DIAGRAM_SECONDS[max(DIAGRAM_SECONDS)])
    elif search == "adaptive":
        per = adaptive_placement_seconds(n, probability_samples)
    else:
        c = check_cost(n)
        per = probability_samples * c + ROUND_RUNS * (TYPICAL_ROUNDS * c + RUN_SECONDS)
    return placements * per


def comm_map_seconds(free_cells: int, pilot_samples: int, obstacles: int = 0) -> float:
    """Predicted seconds of the communication map over ``free_cells`` cells in a world of
    ``obstacles`` boxes (see module notes)."""
    nf = float(free_cells)
    rays = nf * min(pilot_samples, max(free_cells - 1, 1))
    seconds = (COMM_SECONDS + rays * (COMM_PER_RAY + COMM_PER_RAY_OBSTACLE * obstacles)
               + COMM_PER_PAIR * nf**2)
    if free_cells <= ON_DEMAND_ABOVE_CELLS:  # the dense N x N prediction
        seconds += COMM_PER_CUBE * nf**3
    return seconds


def information_seconds(cells: int, robots: int, areas: int, local: bool = False) -> float:
    """Predicted seconds of the planning stage: per robot and area, a constant and an O(N^3)
    factorisation, or, with the local gains (``planning.gain_approximation``), a cost linear
    in N."""
    big_n = float(cells)
    if local:
        return robots * areas * GAIN_LOCAL_PER_CELL * big_n
    return robots * areas * (GAIN_CALL_SECONDS + GAIN_PER_CUBE * big_n**3)


@dataclass(frozen=True)
class WorkEstimate:
    """Predicted seconds of the three dominant parts of a mission."""

    comm_map: float
    meeting_plan: float
    information: float

    @property
    def total(self) -> float:
        return self.comm_map + self.meeting_plan + self.information

    def parts(self) -> dict[str, float]:
        return {"comm map": self.comm_map, "meeting plan": self.meeting_plan,
                "information gains": self.information}

    def describe(self) -> str:
        """``comm map 1.2 s, meeting plan 3.4 s, information gains 0.5 s``."""
        return ", ".join(f"{k} {_duration(v)}" for k, v in self.parts().items())


def _duration(seconds: float) -> str:
    if seconds >= _HOUR:
        return f"{seconds / _HOUR:.3g} h"
    if seconds >= 60:
        return f"{seconds / 60:.3g} min"
    return f"{seconds:.2g} s"


def estimate_work(scenario: Any) -> WorkEstimate:
    """The :class:`WorkEstimate` of a :class:`~rmipp.sim.mission.scenario.Scenario`."""
    nx, ny = scenario.world.grid_size
    cells, n, pl = nx * ny, scenario.team.n, scenario.planning
    return WorkEstimate(
        comm_map=comm_map_seconds(cells, scenario.survey.pilot_samples,
                                  len(scenario.world.obstacles)),
        meeting_plan=meeting_plan_seconds(
            n, pl.areas, pl.subareas, pl.meeting_samples, pl.probability_samples,
            pl.probability_method, pl.meeting_search),
        information=information_seconds(cells, n, pl.areas, pl.local_gains(cells)),
    )


_ADVICE = {
    "meeting plan": (
        "planning.probability_samples",
        "lower planning.probability_samples, planning.meeting_samples or planning.subareas, "
        "or set planning.meeting_search = \"adaptive\"",
    ),
    "comm map": (
        "world.cell_size",
        "raise world.cell_size, shrink world.size or lower survey.pilot_samples",
    ),
    "information gains": (
        "world.cell_size",
        "raise world.cell_size, shrink world.size, or lower planning.areas or team.n",
    ),
}


def check_work(scenario: Any, max_hours: float | None = None) -> str | None:
    """The problem line (``"<key>: ..."``) of a scenario predicted above the work limit the
    user asked for (:func:`work_limit`), naming the keys of its largest part; None when it is
    within the limit or no limit was asked for."""
    limit = work_limit(max_hours)
    est = estimate_work(scenario)
    if limit is None or est.total <= limit:
        return None
    part = max(est.parts(), key=lambda k: est.parts()[k])
    key, advice = _ADVICE[part]
    pl = scenario.planning
    if part == "meeting plan" and pl.meeting_search == "adaptive":
        advice = advice.replace(', or set planning.meeting_search = "adaptive"', "")
    if part == "meeting plan" and uses_diagram(scenario.team.n, pl.probability_method):
        key = "planning.probability_method"
        advice = ("set planning.probability_method = \"monte_carlo\", or lower "
                  "planning.meeting_samples or planning.subareas")
    return (f"{key}: the mission would take about {_duration(est.total)} of computing "
            f"({est.describe()}), above the work limit {_duration(limit)}; {advice} (or raise "
            f"--max-hours / RMIPP_WORK_LIMIT_HOURS)")
