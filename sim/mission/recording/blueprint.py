"""The default layout of a mission recording in the rerun viewer (``rerun.blueprint``).

:func:`default_blueprint` builds it from :class:`Layout`, the few facts about what was recorded
that the layout depends on (robots, world size, meetings, metric names).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import rerun.blueprint as rrb

from rmipp.sim.mission.recording.consensus import QUANTITIES
from rmipp.sim.mission.recording.scene import LEGEND_OFFSET
from rmipp.sim.mission.recording.style import FLOOR

__all__ = ["TABS", "Layout", "default_blueprint"]

#: The tabs on the right, in order (``Layout.active_tab`` names one).
TABS = ("Summary", "Consensus", "W-MSR", "Communication", "Meetings", "Final errors", "Maps",
        "Pose error", "Plan gain")
#: Share of the mission's length left empty right of the consensus series, for the legend.
LEGEND_ROOM = 0.35


@dataclass(frozen=True)
class Layout:
    """What the default layout needs to know about a recording.

    Attributes
    ----------
    names, display : entity-path names and display names of the robots, in index order.
    world : (width, depth) of the world, metres.
    t_end : last ``sim_time`` recorded, seconds.
    consensus_meetings : meetings with a consensus series, in order.
    metric_keys : per-robot metric names (escaped entity-path parts), sorted.
    comm_base : first ``comm_round`` of every meeting with recorded rounds.
    comm_rounds : rounds recorded per meeting.
    active_tab : the tab shown first on the right, one of :data:`TABS`.
    exchange_meetings : meetings with a W-MSR chart (``consensus/<m>/chart``).
    outcome_meetings : meetings whose record the recorder received (``meetings/chart``).
    """

    names: list[str] = field(default_factory=list)
    display: list[str] = field(default_factory=list)
    world: tuple[float, float] = (10.0, 10.0)
    t_end: float = 0.0
    consensus_meetings: list[int] = field(default_factory=list)
    metric_keys: list[str] = field(default_factory=list)
    comm_base: dict[int, int] = field(default_factory=dict)
    comm_rounds: dict[int, int] = field(default_factory=dict)
    active_tab: str = "Summary"
    exchange_meetings: list[int] = field(default_factory=list)
    outcome_meetings: list[int] = field(default_factory=list)


def _world(facts: Layout) -> rrb.Spatial3DView:
    """The world from straight above the centre of the world and its legend, +y up on screen
    (north up, as the maps), high enough for both to fit."""
    w, d = facts.world
    span = w + 2.0 * LEGEND_OFFSET * max(w, d)  # the legend stands right of the world
    trails = rrb.VisibleTimeRanges(timeline="sim_time", start=rrb.TimeRangeBoundary.infinite(),
                                   end=rrb.TimeRangeBoundary.cursor_relative())
    history = {f"world/measurements/{s}{sub}": trails for s in facts.names
               for sub in ("", "/attacked")}
    eye = rrb.EyeControls3D(position=[span / 2, d / 2 + 0.01 * d, 0.95 * max(span, d)],
                            look_target=[span / 2, d / 2, 0.0], eye_up=[0.0, 1.0, 0.0])
    return rrb.Spatial3DView(name="World", origin="/",
                             contents=["+ /world/**", "+ /comm/links"], overrides=history,
                             eye_controls=eye, background=FLOOR, line_grid=False)


def _consensus(facts: Layout, mission: rrb.TimeAxis) -> list[rrb.View | rrb.Container]:
    end = facts.t_end * (1.0 + LEGEND_ROOM) + 1.0
    room = rrb.TimeAxis(view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.absolute(seconds=-0.02 * end),
        end=rrb.TimeRangeBoundary.absolute(seconds=end)))
    steps = rrb.Vertical(
        *[rrb.TimeSeriesView(name=f"{label} of every robot: its own fit, then the agreed value, "
                             "at each meeting", origin=f"consensus/{part}", axis_x=room,
                             plot_legend=rrb.PlotLegend(rrb.Corner2D.RightTop))
          for part, label in QUANTITIES], name="Consensus")
    charts = [rrb.Vertical(
        rrb.Spatial2DView(name=f"meeting {m}: s_k and l_k per iteration, values trimmed",
                          origin=f"consensus/{m}/chart", background=FLOOR),
        rrb.TextDocumentView(name=f"meeting {m}: what W-MSR trimmed",
                             origin=f"consensus/{m}/wmsr"),
        row_shares=[3, 2], name=f"meeting {m}") for m in facts.exchange_meetings]
    wmsr = rrb.Tabs(*charts, name="W-MSR") if charts else rrb.TextDocumentView(
        name="W-MSR", origin="consensus/none")
    meetings = rrb.Spatial2DView(
        name="Meetings", origin="meetings/chart", background=FLOOR) if facts.outcome_meetings \
        else rrb.Vertical(
            rrb.TimeSeriesView(name="P_r: planned at sb*, realised", origin="meetings/P_r",
                               axis_x=mission, axis_y=rrb.ScalarAxis(range=(0.0, 1.05))),
            rrb.TimeSeriesView(name="communication rounds", origin="meetings/rounds",
                               axis_x=mission), name="Meetings")
    return [steps, wmsr, _communication(facts), meetings]


def _communication(facts: Layout) -> rrb.Container | rrb.View:
    tabs = [rrb.Vertical(
        rrb.Horizontal(
            rrb.Spatial2DView(name=f"meeting {m}: P[u -> v] of every link",
                              origin=f"comm/meetings/{m}/links", background=FLOOR),
            rrb.TextDocumentView(name=f"meeting {m}: P[u -> v] and the rounds realising it",
                                 origin=f"comm/meetings/{m}/table"),
            column_shares=[1, 1]),
        rrb.Spatial2DView(name=f"meeting {m}: the rounds (arrows realised, grey failed) "
                          "and their union", origin=f"comm/meetings/{m}/rounds",
                          background=FLOOR),
        row_shares=[1, 1], name=f"meeting {m}") for m in sorted(facts.comm_base)]
    if not tabs:
        return rrb.TextDocumentView(name="Communication", origin="comm/none")
    return rrb.Tabs(*tabs, name="Communication")


def _maps(facts: Layout) -> rrb.Container:
    pairs = list(zip(facts.names, facts.display, strict=True))
    cols = 2 if len(pairs) < 5 else 3  # the true field and n maps
    return rrb.Vertical(
        rrb.Tabs(
            rrb.Grid(rrb.Spatial2DView(name="true field", origin="maps/true_field",
                                       background=FLOOR),
                     *[rrb.Spatial2DView(name=f"{d} mean", origin=f"maps/{s}/mean",
                                         background=FLOOR)
                       for s, d in pairs], grid_columns=cols, name="Mean"),
            rrb.Grid(*[rrb.Spatial2DView(name=f"{d} variance", origin=f"maps/{s}/variance",
                                         background=FLOOR)
                       for s, d in pairs], grid_columns=cols, name="Variance")),
        rrb.TextDocumentView(name="Map colours", origin="maps/legend"),
        row_shares=[8, 1], name="Maps")


def default_blueprint(facts: Layout) -> rrb.Blueprint:
    """The default viewer layout for what was recorded (``facts``).

    Left half: the world seen from above (orbit to tilt it), its legend beside it, over the
    mission log. Right half, one tab each (:data:`TABS`): the Summary; the consensus of every
    robot as steps at each meeting; per meeting, the W-MSR iterations with the trimmed values
    and the communication links, rounds and union; the meetings' P_r and rounds; the final
    errors; the maps; pose error and plan gains. Every default view shows data at the end of
    the mission on ``sim_time``: nothing needs another timeline or a moved cursor. The
    blueprint and selection panels start collapsed, the time panel collapsed to its controls.
    """
    if facts.active_tab not in TABS:
        raise ValueError(f"active_tab={facts.active_tab!r}; expected one of {', '.join(TABS)}")
    pad = 0.03 * max(facts.t_end, 1.0)  # points at the ends are not cut in half
    mission = rrb.TimeAxis(view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.absolute(seconds=-pad),
        end=rrb.TimeRangeBoundary.absolute(seconds=facts.t_end + pad)))
    final = (rrb.Spatial2DView(name="Final errors", origin="metrics/final", background=FLOOR)
             if facts.metric_keys else rrb.TextDocumentView(name="Final errors",
                                                            origin="metrics/none"))
    tabs = [rrb.TextDocumentView(name="Summary", origin="metrics/summary"),
            *_consensus(facts, mission), final, _maps(facts),
            rrb.TimeSeriesView(name="Pose error", origin="metrics/pose_error", axis_x=mission),
            rrb.TimeSeriesView(name="Plan gain", origin="metrics/plan_gain", axis_x=mission)]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(_world(facts), rrb.TextLogView(name="Log", origin="/"),
                         row_shares=[3, 1]),
            rrb.Tabs(*tabs, name="Plots", active_tab=TABS.index(facts.active_tab)),
            column_shares=[1, 1]),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
        # Following: the cursor starts at the end of the mission, where every view has data.
        rrb.TimePanel(timeline="sim_time", state="collapsed", play_state="following"),
        collapse_panels=False)
