"""The ``[team]`` and ``[attack]`` tables: the robots and the compromised ones."""

from rmipp.sim.mission.scenario.values import (
    Point,
    boolean,
    choice,
    derived,
    indices,
    integer,
    optional,
    positions,
    real,
    span,
    table,
    vector,
)

#: The largest team (:data:`rmipp.resilience.robustness.MAX_NODES`, mirrored so that the schema
#: imports without numpy; a test keeps the two equal).
MAX_NODES = 20


@table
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
        ``"right"`` (default): spread likewise over the right column; or n explicit positions;
        or ``"robust"`` (beyond the paper): n distinct free cells of the last area chosen
        offline for the highest probability that the final meeting's communication graph is
        (F+1, F+1)-robust, from the communication GPs' predicted links (paper eq. 6-7), as the
        meeting subareas are chosen (:mod:`rmipp.planning.goal_placement`). Then
        ``goal_positions`` stays empty until a mission resolves it
        (:func:`rmipp.sim.mission.setup.resolve_goals`), and each robot takes the nearest cell
        of the placement (the linear assignment of the meetings).
    speed : float
        Maximum linear speed, m/s (> 0). Default 0.5.
    start_positions, goal_positions : tuple of (float, float)
        The n resolved positions (filled by the loader; not keys of the file). Empty goal
        positions with ``goals = "robust"`` until a mission chooses them.
    """

    n: integer(2, MAX_NODES) = 4
    starts: positions("left") = "left"
    goals: positions("right", "robust") = "right"
    speed: real(0.0, lo_open=True) = 0.5
    start_positions: tuple[Point, ...] = derived(())
    goal_positions: tuple[Point, ...] = derived(())

    @property
    def robust_goals(self) -> bool:
        """``goals = "robust"``: the final goal cells are chosen offline by P_r."""
        return self.goals == "robust"


@table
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
    count : int or None
        Draw this many attacker indices per run from the seed instead of using ``robots``
        (:func:`rmipp.sim.mission.venue.attacker_indices`). Default None: use ``robots``.
    beyond_tolerance : bool
        Allow more attackers than consensus.F (default false): W-MSR still trims F values, so
        its guarantee no longer holds; for experiments that show where it ends.
    shape : str or None
        ``"uniform"`` (or absent, the default): the paper's independent offsets U(a, b) per
        reading. ``"smooth"``: the attackers collude on one bias ``c + g(x)`` at the reading's
        position, ``c ~ U(a, b)`` drawn once per run and ``g`` an SE GP sample
        (:class:`rmipp.sim.physics.field.SmoothBiasInjection`).
    smooth_signal, smooth_length : float or None
        Signal scale and length scale (m) of ``g`` (> 0). Defaults 0.5 and 2.0. Only with
        ``shape = "smooth"``.
    """

    robots: indices = (0,)
    injection: span(real()) = (2.0, 4.0)
    behaviour: choice("paper", "stubborn", "byzantine") = "paper"
    stubborn_value: optional(vector(2, real(0.0, lo_open=True), "numbers > 0 [signal, length]")) = (
        None)
    byzantine_factors: vector(2, real(0.0, lo_open=True), "factors > 0 [low, high]") = (0.25, 4.0)
    count: optional(integer(0)) = None
    beyond_tolerance: boolean = False
    shape: optional(choice("uniform", "smooth")) = None
    smooth_signal: optional(real(0.0, lo_open=True)) = None
    smooth_length: optional(real(0.0, lo_open=True)) = None
