"""Predicted computing time of a mission, from the scenario alone, before any work.

A cost, not a validity rule: :func:`~rmipp.sim.mission.scenario.load_scenario` accepts a
scenario however long it would take (it refuses only what cannot fit in memory,
:mod:`.feasibility`); ``rmipp validate`` prints the predicted time and memory of every accepted
file, and ``rmipp validate`` and ``rmipp run`` refuse a scenario predicted above a limit only
when one is asked for (``--max-hours``, or the environment variable
``RMIPP_WORK_LIMIT_HOURS``), naming the keys that feed the largest part. Three parts dominate a
mission's wall time and each has a model here, in seconds, that costs O(1) to evaluate (nothing
of size N^2 is allocated):

- the communication map (paper III-B, eq. 7;
  :meth:`rmipp.sim.physics.comms.CommunicationMap.build`): the shared hyperparameter fit (a
  constant), the N^2 pilot keys, kernel and weight matrices over the free cells, the (N, N) x
  (N, N) prediction product and the batched Cholesky of the ``pilot_samples`` targets of every
  cell: ``C0 + A N^2 + B N^3 + (B / 2) N m^3 / 3``;
- the offline meeting plan (eq. 9, Algorithm 1 lines 1-8; :func:`rmipp.planning.meetings.
  select_meetings`): ``(m - 1) f K`` placements, each ``probability_samples`` sampled graphs
  and the expected rounds from 10,000 simulated runs (about :data:`TYPICAL_ROUNDS` checks
  each), every graph an exact (r, s)-robustness check of cost ``c(n) = a + b n^2 2^n``
  (:func:`rmipp.resilience.robustness.is_rs_robust`, O(n^2 2^n)); where the exact decision
  diagram is used (``"exact"``, or ``"auto"`` with at most 30 uncertain links) a placement
  costs at most a dense diagram build, :data:`DIAGRAM_SECONDS` by team size. The adaptive
  search samples less: the exhaustive figure is its upper bound;
- the information gains (Krause et al. 2008, eq. 6; :func:`rmipp.planning.information.
  information_gains`): one O(N^3) Cholesky factorisation and inversion per robot and area,
  and its kernel matrix: ``n m (G N^3 + H N^2)``.

Calibration (this machine: a shared 2-core Xeon at 2.0 GHz, one BLAS thread, as ``rmipp``
runs; ``benchmarks/calibrate_work.py`` measures again and prints model against measurement):

- communication map, 40 pilot targets, at N = 625 and 4,900 cells: 1.0 s and 21.8 s measured
  (the (N, N) product alone 11.7 s at 4,900: 20 GFlop/s, which gives B); the model gives 0.84 s
  and 22.1 s, and 4.7 s at 2,500 cells (6.1 s measured);
- information gains and kernel at N = 625 and 2,500 cells: 0.10 s and 3.1 s a call measured
  (4,900 cells: 17.1 s); the model gives 0.11 s, 2.9 s and 16.1 s;
- robustness checks, r = s = 2, at n = 6 and 14: 6 us and 10.8 ms a graph measured; the model
  is within a factor 3 over n = 4..16 (pessimistic at n = 8..12: 31 us measured at n = 8, 58 us
  modelled); dense diagram builds 0.08 s (n = 4), 0.15 s (n = 5), 12 s (n = 6, with the exact
  rounds);
- above 1,024 free cells the communication map is evaluated on demand and, above 4,096 cells,
  the information gains are local (``planning.gain_approximation = "auto"``): both are linear
  in N; world_50m (2,500 cells) and world_100m (10,000 cells), kinematic missions: comm map
  1.6 s and 7.7 s measured (model 2.4 s and 7.7 s), local gains 0.18 s and 0.68 s a call
  (model 0.18 s and 0.70 s);
- meeting plans of two shipped scenarios: quickstart (16 placements, exact diagrams) 0.4-1.1 s
  measured, 1.3 s modelled; paper_n4_f1 (200 placements, 4,000 graphs and 10,000 rounds runs
  each, mean E[T] 14.4 rounds) 64-131 s measured over three runs, 70 s modelled.

The machine is shared, so single figures vary by up to 2x; the tests hold the models to a
factor of 5 on small cases, except the meeting plan of a well-connected world, where most
simulated runs need one round instead of :data:`TYPICAL_ROUNDS`: it may take ten times less
than predicted (quickstart, Monte Carlo: 0.32 s measured, 2.7 s modelled; world_50m and
world_100m with the adaptive search: 2.2 s and 3.8 s measured, 42 s and 64 s modelled). The
adaptive search is modelled at the exhaustive figure over :data:`ADAPTIVE_SPEEDUP`, the
smallest speed-up measured, up to 11 robots. From 12 robots on the robustness checks rest on
certificates (violating pairs, the small-set search) whose cost the formula ``c(n)`` no longer
describes (at n = 16 it predicted 47 h for a plan that takes minutes); there the adaptive plan
is modelled by its measured CPU seconds per placement (:data:`ADAPTIVE_PLACEMENT_SECONDS`:
0.125 s at 12 robots, 0.87 s at 16, 3.95 s at 20, paper_n7_f2 world: 24.9 s, 86.8 s and
394.6 s CPU for plans of 200, 100 and 100 placements).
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

# communication map: C0 + A N^2 + B N^3 (+ the batched pilot Cholesky at B / 2 per flop)
COMM_SECONDS = 0.66
COMM_PER_PAIR = 4.0e-7
COMM_PER_CUBE = 1.0e-10
# robustness check of one graph: a + b n^2 2^n seconds
CHECK_SECONDS = 2.0e-6
CHECK_PER_SUBSET = 3.4e-9
#: Runs of the expected-rounds simulation per placement (resilience.rounds.expected_rounds).
ROUND_RUNS = 10_000
#: Checks per simulated run, the mean over placements (paper_n4_f1: median 1.9, mean 14.4:
#: placements in poorly connected subareas need tens to hundreds of rounds).
TYPICAL_ROUNDS = 10.0
#: Overhead of one simulated run besides its checks, seconds.
RUN_SECONDS = 5.0e-6
#: Seconds of a dense exact diagram build (and its rounds) by team size (at most).
DIAGRAM_SECONDS = {2: 0.01, 3: 0.02, 4: 0.08, 5: 0.15, 6: 12.0}
#: Uncertain links up to which ``"auto"`` builds the diagram (resilience.diagram).
AUTO_MAX_UNCERTAIN = 30
# information gains of one robot in one area: G N^3 + H N^2
GAIN_PER_CUBE = 9.0e-11
GAIN_PER_PAIR = 2.3e-7
#: Local information gains (planning.local_information): seconds per grid cell and call.
GAIN_LOCAL_PER_CELL = 7.0e-5
#: Above this many free cells the communication map is evaluated on demand (mirrors
#: ``rmipp.sim.physics.comms.DENSE_MAX_CELLS``; a test keeps the two equal).
ON_DEMAND_ABOVE_CELLS = 1024
#: On-demand communication map: seconds per free cell (the N x m pilot weights and the
#: batched pilot Cholesky; no N^2 term).
COMM_ON_DEMAND_PER_CELL = 7.0e-4
#: The adaptive meeting search's speed-up over the exhaustive one, the smallest measured on
#: paper_n7_f2 (docs/scaling.md, "Meeting plan": 3.5x worst, 8.0x median over 22 worlds).
ADAPTIVE_SPEEDUP = 3.5
#: From this team size on the robustness checks use certificates
#: (``rmipp.resilience.robustness.CERTIFICATE_MIN_NODES``; a test keeps the two equal) and the
#: adaptive plan is modelled by :data:`ADAPTIVE_PLACEMENT_SECONDS`, not by ``check_cost``.
CERTIFICATE_MIN_NODES = 12
#: Measured CPU seconds per placement of the adaptive plan with certificates, by team size, in
#: the paper_n7_f2 world with 4,000 graphs a placement (``benchmarks/bench_scale.py
#: ::test_meeting_plan_large_team`` and ``scripts/team_size_scaling.py --plan-cpu``;
#: docs/scaling.md, "Team size"); log-linear in n between and beyond them.
ADAPTIVE_PLACEMENT_SECONDS = {12: 0.125, 16: 0.87, 20: 3.95}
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
    """Seconds per placement of the adaptive plan from :data:`CERTIFICATE_MIN_NODES` robots on:
    :data:`ADAPTIVE_PLACEMENT_SECONDS` interpolated log-linearly in n (extrapolated along the
    nearest two points), scaled by the budget of graphs a placement."""
    sizes = sorted(ADAPTIVE_PLACEMENT_SECONDS)
    lo = max([k for k in sizes if k <= n] or sizes[:1])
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
    """Predicted seconds of the offline meeting plan (see module notes); the adaptive search
    is predicted at the exhaustive figure over :data:`ADAPTIVE_SPEEDUP`, and from
    :data:`CERTIFICATE_MIN_NODES` robots on by its measured cost a placement
    (:func:`adaptive_placement_seconds`)."""
    placements = max(areas - 1, 0) * subareas * meeting_samples
    if uses_diagram(n, method):
        per = DIAGRAM_SECONDS.get(n, DIAGRAM_SECONDS[max(DIAGRAM_SECONDS)])
    elif search == "adaptive" and n >= CERTIFICATE_MIN_NODES:
        per = adaptive_placement_seconds(n, probability_samples)
    else:
        c = check_cost(n)
        per = probability_samples * c + ROUND_RUNS * (TYPICAL_ROUNDS * c + RUN_SECONDS)
        if search == "adaptive":
            per /= ADAPTIVE_SPEEDUP
    return placements * per


def comm_map_seconds(free_cells: int, pilot_samples: int) -> float:
    """Predicted seconds of the communication-map build over ``free_cells`` cells."""
    nf = float(free_cells)
    m = float(min(pilot_samples, max(free_cells - 1, 1)))
    pilot = 0.5 * COMM_PER_CUBE * nf * m**3 / 3.0
    if free_cells > ON_DEMAND_ABOVE_CELLS:  # no N x N matrices: linear in the cells
        return COMM_SECONDS + COMM_ON_DEMAND_PER_CELL * nf * m / 40.0 + pilot
    return COMM_SECONDS + COMM_PER_PAIR * nf**2 + COMM_PER_CUBE * nf**3 + pilot


def information_seconds(cells: int, robots: int, areas: int, local: bool = False) -> float:
    """Predicted seconds of the information gains: one O(N^3) call per robot and area, or,
    with the local gains (``planning.gain_approximation``), one linear in N."""
    big_n = float(cells)
    if local:
        return robots * areas * GAIN_LOCAL_PER_CELL * big_n
    return robots * areas * (GAIN_PER_CUBE * big_n**3 + GAIN_PER_PAIR * big_n**2)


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
        comm_map=comm_map_seconds(cells, scenario.survey.pilot_samples),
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
