"""The ``[planning]`` and ``[consensus]`` tables: Algorithm 1's areas and meetings, and the
information exchange at a meeting."""

import math

from rmipp.sim.mission.scenario.values import choice, integer, real, table, travel_budget

#: ``gain_approximation = "auto"`` uses the exact gains up to this many grid cells (the
#: shipped worlds have 144 and 625; at 4,096 cells the exact prior of a robot takes 128 MiB).
LOCAL_ABOVE_CELLS = 4096


@table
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
        ``"adaptive"`` (default): the subareas race, the expected rounds are sampled to a
        tolerance (:func:`rmipp.planning.meetings.select_meetings`; on paper_n7_f2 the same sb*
        as the exhaustive search in 40 of 40 worlds at 7x less CPU, docs/scaling.md);
        ``"exhaustive"``: every placement of every subarea gets the full budget (the paper's
        procedure).
    meeting : str
        ``"planned"`` (default): meet at sb* (Algorithm 1, line 7); ``"random"``: at the
        per-run random subarea sb^r (an experiment switch, :mod:`rmipp.sim.mission.venue`).
    placement : str
        ``"best"`` (default): the sampled placement of highest P_r in the subarea;
        ``"random"``: one of the K sampled placements, drawn per run.
    gain_approximation : str
        How each robot's mutual-information gains are computed (paper III-D, Krause 2008
        eq. 6): ``"exact"`` over the prior of all N cells (N x N memory, O(N^3) work per robot
        and area), ``"local"`` from the neighbourhood of each candidate
        (:mod:`rmipp.planning.local_information`, no N x N matrix), or ``"auto"`` (default):
        exact up to :data:`LOCAL_ABOVE_CELLS` grid cells, local above.
    gain_radius : float
        Neighbourhood radius of the local gains, in length scales (> 0). Default 4.0 (largest
        gain error about 2e-3 nats against the exact gains in the tests).
    planner : str
        How each area's paths are planned (:mod:`rmipp.planning.planners`): ``"paper"``
        (default: one highest-MI cell per robot, paper III-D), ``"budgeted"`` (paths filled
        with the legs that add the most information per metre until the area's budget,
        ``budget`` and the time to the meeting ``motion.max_area_time`` at ``team.speed``,
        is used), ``"lawnmower"`` (boustrophedon
        strips within the budget) or ``"random"`` (seeded random waypoints within it).
    redundancy : int
        k, the number of robots that sense every planned region of an area (>= 1, at most
        team.n; beyond the paper, :mod:`rmipp.planning.redundancy`). Default 1: the paper's
        planner. With k > 1 the robots plan in squads of at least k that drive one path, so
        that no region rests on a single robot's readings; needs an unlimited budget.
    """

    areas: integer(1) = 3
    subareas: integer(1) = 10
    alpha: real(1.0) = 2.0
    budget: travel_budget = math.inf
    meeting_samples: integer(1) = 10
    probability_method: choice("auto", "exact", "monte_carlo") = "auto"
    probability_samples: integer(1) = 20000
    meeting: choice("planned", "random") = "planned"
    placement: choice("best", "random") = "best"
    meeting_search: choice("exhaustive", "adaptive") = "adaptive"
    gain_approximation: choice("auto", "exact", "local") = "auto"
    gain_radius: real(0.0, lo_open=True) = 4.0
    planner: choice("paper", "budgeted", "lawnmower", "random") = "paper"  # planners.PLANNERS
    redundancy: integer(1) = 1

    def local_gains(self, cells: int) -> bool:
        """Whether a world of ``cells`` grid cells plans with the local gains."""
        if self.gain_approximation == "auto":
            return cells > LOCAL_ABOVE_CELLS
        return self.gain_approximation == "local"


@table
class ConsensusConfig:
    """The ``[consensus]`` table: the information exchange at a meeting.

    Attributes
    ----------
    rule : str
        ``"wmsr"`` (default): W-MSR resilient consensus (LeBlanc 2013), the paper's R;
        ``"linear"``: linear consensus (paper eq. 5), the non-resilient baseline NR.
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

    rule: choice("wmsr", "linear") = "wmsr"
    F: integer(0) = 1
    max_rounds: integer(1) = 30
    iterations: integer(1) = 50
    window: integer(0) = 0
    tolerance: real(0.0, lo_open=True) = 1e-4
