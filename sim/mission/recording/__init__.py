"""Record a mission to a rerun ``.rrd`` file.

:class:`RerunRecorder` (:mod:`.recorder`) logs the entities; :mod:`.blueprint` lays out the
default viewer (one tab per view, every one alive at the end of the mission); :mod:`.scene`
logs the static world and its legend, :mod:`.marks` the plans and readings, :mod:`.meetings`
the rounds (:mod:`.comm`), consensus (:mod:`.consensus`, :mod:`.wmsr`) and records of the
meetings; :mod:`.bars` draws the bar charts; :mod:`.summary` writes the Markdown tables;
:mod:`.style` holds the colours and shapes they share.

Entity paths (``<name>`` is a robot name, ``<m>`` a meeting index, ``<key>`` a metric name):

============================== ========================================================= =====
path                           content                                                    when
============================== ========================================================= =====
world                          ViewCoordinates (right-handed, z up)                       static
world/bounds                   LineStrips3D: outline of [0, w] x [0, d]                   static
world/obstacles                Boxes3D (solid, rotated by yaw)                            static
world/grid                     Points3D at cell centres (free dim, blocked dark red)      static
world/grid/blocked             Boxes3D: flat dark-red squares on blocked cells            static
world/areas/<a>                LineStrips3D: area outline (grey)                          static
world/areas/<a>/subareas       LineStrips3D: subarea outlines, P_r scores on hover        static
world/meetings                 LineStrips3D: chosen meeting subareas (yellow)             static
world/meetings/labels          Points3D: "meeting <a>: P_r" labels, staggered             static
world/meetings/final           LineStrips3D: final meeting around the goals               static
world/starts, world/goals      Points3D, robot names on hover                             static
world/robots/<name>            Boxes3D (labelled) + Arrows3D: true pose and heading       poses
world/robots/<name>/estimate   Points3D + Arrows3D: estimated pose                        poses
world/trails/<name>            LineStrips3D: driven path so far (decimated)               poses
world/plans/<name>             LineStrips3D: current plan (thin, translucent); ``/q``     plans
                               Points3D: MI location
world/measurements/<name>      Points3D coloured by value, at the time of each reading    readings
world/measurements/<name>/     Points3D: larger red discs under an attacked robot's       readings
attacked                       readings (a red ring seen from above)
maps/true_field                Image: true field (viridis, blocked cells grey)            static
maps/<name>/mean, /variance    Image: learned GP mean and variance (viridis)              maps
maps/fused/<name>[/variance]   Image: fused map mean and variance ([fusion] on)           maps
maps/legend                    TextDocument: colour ranges of the maps                    static
comm/meetings/<m>/links        Arrows2D + labels: every directed link u -> v of meeting   rounds
                               m coloured and widened by P[u, v], colour scale
comm/meetings/<m>/rounds/<i>   Arrows2D: realised links of round i (grey lines: failed),  rounds
                               the last panel the union and whether it is robust
comm/links                     LineStrips3D: u -> v half-links coloured by P[u, v];       rounds
                               cleared when driving resumes
comm/robust, comm/edges/*      Scalars: robustness flag, realised and union edge counts   rounds
consensus/s_k|l_k/<name>       Scalars as steps: own fit at a meeting, agreed value      meetings
                               just after, held to the end; ``/truth``: true value
consensus/<m>/signal/<name>    Scalars: s_k per iteration (timeline consensus_round)      meetings
consensus/<m>/length/<name>    Scalars: l_k per iteration (timeline consensus_round)      meetings
consensus/<m>/chart            2D chart: every robot's s_k and l_k per W-MSR iteration,   meetings
                               red crosses on the values trimmed
consensus/<m>/wmsr             TextDocument: values trimmed per sender, iteration 1       meetings
consensus/<m>/log              TextLog: rule, iterations, convergence                     meetings
meetings/chart                 2D bars: P_r and rounds at sb* and sb^r of every meeting   meetings
meetings/P_r/*, /rounds/*      Scalars as points: the same per meeting on sim_time        meetings
metrics/<key>, /<key>/<name>   Scalars drawn as points: team and per-robot metrics        metrics
metrics/final                  2D bars: every robot's final errors, attacker framed       metrics
metrics/summary                TextDocument (Markdown): truth, robots, meetings, team     metrics
metrics/pose_error/<name>      Scalars: distance between true and estimated position      poses
metrics/plan_gain/<name>       Scalars drawn as points: MI gain of each plan              plans
world/legend/*                 Points, lines, a box: what the world's marks mean          static
log                            TextLog: mission events with level                         events
============================== ========================================================= =====

Timelines: ``sim_time`` (duration, seconds) for everything in the mission; ``consensus_round``
(sequence, from 0 in every meeting) for the consensus series, which the viewer plots once that
timeline is selected; ``comm_round`` (sequence) on the ``comm/*`` entities, to step through the
rounds of a meeting, which all share one ``sim_time``: round ``k`` of meeting ``m`` is at
``comm_round = 1000 * m + k`` (later only if an earlier meeting used 1000 rounds or more). Views
that need one of these timelines say so in their name. No wall-clock ``log_time`` is recorded.

Poses arrive at several Hz; they are buffered and sent with ``send_columns`` every
``flush_every`` samples and on close. The pose and trail series are the only long ones. Nothing
static is logged on an entity that only gets its position over time, so a timeline without
poses (``comm_round``, ``consensus_round``) shows no robots at the origin.
"""

from rmipp.sim.mission.recording.recorder import RerunRecorder
from rmipp.sim.mission.recording.style import COMM_ROUND_STRIDE

__all__ = ["COMM_ROUND_STRIDE", "RerunRecorder"]
