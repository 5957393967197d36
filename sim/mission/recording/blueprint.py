"""The default layout of a mission recording in the rerun viewer (``rerun.blueprint``).

:func:`default_blueprint` builds it from :class:`Layout`, the few facts about what was recorded
that the layout depends on (robots, world size, meetings, metric names).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import rerun.blueprint as rrb

from rmipp.sim.mission.recording.consensus import QUANTITIES
from rmipp.sim.mission.recording.style import FLOOR

__all__ = ["Layout", "default_blueprint"]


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
    active_tabs : the tab shown first on the right: (0 maps or 1 communication, plot tab index
        with 0 the Summary, 1 consensus, 2 meetings, 3 final errors, 4 pose error, 5 plan gain).
    """

    names: list[str] = field(default_factory=list)
    display: list[str] = field(default_factory=list)
    world: tuple[float, float] = (10.0, 10.0)
    t_end: float = 0.0
    consensus_meetings: list[int] = field(default_factory=list)
    metric_keys: list[str] = field(default_factory=list)
    comm_base: dict[int, int] = field(default_factory=dict)
    comm_rounds: dict[int, int] = field(default_factory=dict)
    active_tabs: tuple[int, int] = (0, 0)


def default_blueprint(facts: Layout) -> rrb.Blueprint:
    """The default viewer layout for what was recorded (``facts``).

    Left, most of the window: the world seen from above (orbit to tilt it) over the mission
    log. Right: maps and communication tabs over the plot tabs (the Summary first, then the
    consensus and the meetings on ``sim_time``, end-of-mission errors, pose error and plan
    gains). Every default view shows data at the end of the mission on ``sim_time``; the
    per-iteration consensus (``consensus_round``) and per-round robustness (``comm_round``)
    series stay in the recording for views added by hand. The blueprint and selection panels
    start collapsed; the time panel is on ``sim_time``.
    """
    pairs = list(zip(facts.names, facts.display, strict=True))
    w, d = facts.world
    trails = rrb.VisibleTimeRanges(timeline="sim_time", start=rrb.TimeRangeBoundary.infinite(),
                                   end=rrb.TimeRangeBoundary.cursor_relative())
    history = {f"world/measurements/{s}{sub}": trails for s, _ in pairs
               for sub in ("", "/attacked")}
    # Straight down on the world centre with +y up on screen (north up, as the maps), high
    # enough for the whole world to fit.
    eye = rrb.EyeControls3D(position=[w / 2, d / 2 + 0.01 * d, 1.05 * max(w, d)],
                            look_target=[w / 2, d / 2, 0.0], eye_up=[0.0, 1.0, 0.0])
    world = rrb.Spatial3DView(name="World", origin="/",
                              contents=["+ /world/**", "+ /comm/links"], overrides=history,
                              eye_controls=eye, background=FLOOR, line_grid=False)
    logs = rrb.TextLogView(name="Log", origin="/")
    cols = 3 if len(pairs) > 3 else 2
    maps = rrb.Vertical(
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
        row_shares=[5, 1], name="Maps")
    comms = rrb.Tabs(
        rrb.GraphView(name="Rounds and union (latest meeting)", origin="comm/rounds"),
        rrb.GraphView(name="Realised links", origin="comm/graph"),
        rrb.GraphView(name="Union of rounds", origin="comm/union"),
        name="Communication")
    # The whole mission, with a margin so that points at its ends are not cut in half.
    pad = 0.03 * max(facts.t_end, 1.0)
    mission = rrb.TimeAxis(view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.absolute(seconds=-pad),
        end=rrb.TimeRangeBoundary.absolute(seconds=facts.t_end + pad)))
    corner = rrb.PlotLegend(rrb.Corner2D.RightBottom)
    consensus = rrb.Grid(
        *[rrb.TimeSeriesView(name=f"{label} before / after each meeting",
                             origin=f"consensus/{part}",
                             axis_x=mission, plot_legend=corner)
          for part, label in QUANTITIES],
        grid_columns=1, name="Consensus")
    meetings = rrb.Grid(
        rrb.TimeSeriesView(name="P_r planned / realised", origin="meetings/P_r", axis_x=mission,
                           axis_y=rrb.ScalarAxis(range=(0.0, 1.05)), plot_legend=corner),
        rrb.TimeSeriesView(name="communication rounds", origin="meetings/rounds",
                           contents=["+ $origin"], axis_x=mission, plot_legend=corner),
        grid_columns=1, name="Meetings")
    plots = [rrb.TextDocumentView(name="Summary", origin="metrics/summary"), consensus, meetings]
    if facts.metric_keys:
        plots.append(rrb.Grid(*[rrb.BarChartView(name=f"{key} per robot (index)",
                                                 origin=f"metrics/final/{key}")
                                for key in facts.metric_keys],
                              name="Final errors"))
    plots += [rrb.TimeSeriesView(name="Pose error", origin="metrics/pose_error", axis_x=mission),
              rrb.TimeSeriesView(name="Plan gain", origin="metrics/plan_gain", axis_x=mission)]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(world, logs, row_shares=[3, 1]),
            rrb.Vertical(rrb.Tabs(maps, comms, active_tab=facts.active_tabs[0]),
                         rrb.Tabs(*plots, name="Plots", active_tab=facts.active_tabs[1]),
                         row_shares=[1, 1]),
            column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
        # Following: the cursor starts at the end of the mission, where every view has data.
        rrb.TimePanel(timeline="sim_time", state="expanded", play_state="following"),
        collapse_panels=False)

