"""Map fusion in the mission: blocks of readings exchanged at every meeting, fused maps at the end.

The mission glue of :mod:`rmipp.planning.fusion` (the design, the proof and the measurements:
``docs/fusion.md``). The loop tells :class:`TeamFusion` every area's announced plans
(:meth:`~TeamFusion.on_plan`) and every meeting's communication graph
(:meth:`~TeamFusion.on_meeting`), where each robot wraps the readings it took in the area into a
signed block. At the end (:meth:`~TeamFusion.finish`) the attackers' blocks are made
(``[fusion] attack``: the paper's injected readings or an attack of the suite,
:mod:`rmipp.planning.fusion.suite`), the blocks flood meeting by meeting over the recorded
graphs, honest robots relaying every version they hold (:func:`~rmipp.planning.fusion.flood`,
content digests), and every honest robot builds its fused map from what it holds:

- ``"naive"``: the GP of the pilot readings, its own and every block it holds;
- ``"resilient"``: convictions (equivocation, off-plan readings, the statistic against its own
  data), growth and disputes (:func:`~rmipp.planning.fusion.team.screen_robot`) choose the
  pooled peers; the GP of the pilot readings, its own and the pooled readings is the proposal,
  which the trimmed hull of single-peer maps then clips (:mod:`rmipp.planning.fusion.hull`)
  unless every possible attacker was convicted.

The proposal's hyperparameters are fitted to its data exactly as the centralised baseline fits
its own (same start, same restarts, same seed), so that with nobody attacking, every possible
attacker convicted or F = 0 and perfect links the fused map *is* the centralised honest GP. The
hull's maps use the robot's consensus hyperparameters, so its own map in the hull is exactly the
map the robot scores. The baselines of the record:

- ``centralised_*``: one GP of all honest robots' readings and the pilot readings, fitted to them;
- ``naive_*``: mean over the honest robots of naive pooling;
- ``pointwise_wmsr_*``: mean over the honest robots of per-location W-MSR on the robots' own
  maps (:func:`~rmipp.planning.fusion.pointwise_wmsr`), the baseline that fails.

Fusion never changes what the robots do (paths, consensus): the paper's numbers stay the same,
and with ``method = "none"`` nothing of this runs.
"""

from __future__ import annotations

import copy
import hashlib
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.fusion import GainCache, Source, flood, pointwise_wmsr
from rmipp.planning.fusion.exchange import block_bytes, content_digest
from rmipp.planning.fusion.hull import clip_to_hull
from rmipp.planning.fusion.suite import Payload, Setting, craft
from rmipp.planning.fusion.team import Received, screen_robot, version_order, view_of
from rmipp.planning.gp import Hyperparameters, condition, fit_hyperparameters, se_kernel
from rmipp.planning.scores import map_scores
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.mission.setup import RobotState

__all__ = ["FUSION_TAG", "TeamFusion", "start_fusion"]

log = logging.getLogger(__name__)

#: Mixed into the mission seed for the fusion's own streams (fits, the adversary's noise).
FUSION_TAG = 0xF05E

Block = tuple[int, int]  # (originator, meeting)
Version = tuple[int, int, str]  # (originator, meeting, content digest)


def _rounded(hyper: Hyperparameters) -> Hyperparameters:
    """Hyperparameters to 4 significant digits: robots whose consensus agrees share gains."""
    return Hyperparameters(*(float(f"{v:.4g}") for v in hyper.as_array()))


@dataclass
class TeamFusion:
    """The fusion state of one mission (built by the loop when ``[fusion] method`` is not none).

    Parameters
    ----------
    scenario : the mission's scenario.
    seed : the mission's seed.
    attacked : per robot, compromised or not.
    pilot : (x, y) the pilot readings every robot starts with.
    centres : (N, 2) every cell centre (fused maps are reported there).
    free : indices of the free cells (where maps are screened and scored).
    truth : (k,) the true field at the free cells.
    field_value : the true field as a function of positions (the omniscient adversary's view).
    """

    scenario: Scenario
    seed: int
    attacked: list[bool]
    pilot: tuple[NDArray[np.float64], NDArray[np.float64]]
    centres: NDArray[np.float64]
    free: NDArray[np.intp]
    truth: NDArray[np.float64]
    field_value: Any
    injections: dict[int, Any] = field(default_factory=dict)
    blocks: dict[Block, tuple[NDArray, NDArray]] = field(default_factory=dict)
    clean: dict[Block, NDArray] = field(default_factory=dict)
    plans: dict[Block, NDArray] = field(default_factory=dict)
    unions: list[tuple[int, NDArray[np.bool_]]] = field(default_factory=list)
    seen: list[int] = field(default_factory=list)
    _caches: dict[Hyperparameters, GainCache] = field(default_factory=dict)
    #: Fitted maps and baselines by their inputs; shallow copies (counterfactuals, the suite's
    #: evaluations of other attacks) share it, which is sound since every key names its data.
    _memo: dict[tuple, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.attacked)
        self.seen = [1] * n  # RobotState.positions[0] is the pilot survey
        self.method = self.scenario.fusion.method
        self.F = self.scenario.consensus.F
        self.tau = self.scenario.fusion.threshold
        self.cells = self.centres[self.free]
        self._offsets: dict[int, list[NDArray]] = {}
        for i, injection in self.injections.items():
            self._watch(i, injection)

    def _watch(self, robot: int, injection: Any) -> None:
        """Keep the offsets a false-data injection adds (same draws, same values), so that the
        compromised robots' clean readings are known for the suite and for counterfactual
        evaluations (:meth:`finish` with ``attacked``)."""
        injection.corrupt = _OffsetRecorder(injection.corrupt, self._offsets, robot)

    # ------------------------------------------------------------------ the mission's hooks
    def on_plan(self, area: int, paths: Sequence[NDArray[np.intp]]) -> None:
        """The plans announced for ``area`` (cells of every robot's path, in planning order):
        what makes a block admissible (:mod:`rmipp.planning.fusion.admissibility`)."""
        for robot, cells in enumerate(paths):
            self.plans[(robot, int(area))] = self.centres[np.asarray(cells, dtype=np.intp)]

    def on_meeting(self, area: int, robots: Sequence[RobotState], union: NDArray[np.bool_]) -> None:
        """Wrap every robot's new readings into a block; keep the meeting's graph."""
        for i, robot in enumerate(robots):
            new_x, new_y = robot.positions[self.seen[i]:], robot.values[self.seen[i]:]
            self.seen[i] = len(robot.positions)
            offsets = self._offsets.pop(i, [])
            if new_x:
                y = np.concatenate(new_y)
                self.blocks[(i, area)] = (np.concatenate(new_x), y)
                self.clean[(i, area)] = y - np.concatenate(offsets) if offsets else y
        self.unions.append((int(area), np.asarray(union, dtype=bool)))

    # ------------------------------------------------------------------ the exchange
    def _received(self, versions: dict[Version, tuple[NDArray, NDArray]]) -> Received:
        fu = self.scenario.fusion
        plans = self.plans if self.plans else None
        return Received(Source("pilot", *self.pilot), versions, plans, fu.plan_tolerance)

    def _replay(self, versions: dict[Version, tuple[NDArray, NDArray]],
                sends: dict[int, dict[int, set[Version]]] | None,
                ) -> tuple[list[set[Version]], list[dict[str, Any]]]:
        """Flood ``versions`` meeting by meeting over the recorded graphs (module docstring)."""
        n = len(self.attacked)
        holdings: list[set[Version]] = [set() for _ in range(n)]
        honest = ~np.asarray(self.attacked, dtype=bool)
        meetings = []
        for area, union in self.unions:
            fresh = {v for v in versions if v[1] == area}
            for v in fresh:  # an originator holds what it signed
                holdings[v[0]].add(v)
            now = {v: block_bytes(len(versions[v][1])) for v in versions if v[1] <= area}
            offer = None if sends is None else {
                a: {r: {v for v in vs if v[1] == area} for r, vs in per.items()}
                for a, per in sends.items()}
            holdings, link = flood(holdings, union, now, relays=honest, sends=offer)
            meetings.append({"area": area, "link_bytes": link.tolist(),
                             "total_bytes": int(link.sum()),
                             "blocks_held": [len(h) for h in holdings]})
        return holdings, meetings

    def _truthful(self) -> dict[Version, tuple[NDArray, NDArray]]:
        """Every block as an honest robot sends it (the attackers' clean readings)."""
        out = {}
        for b, (x, y) in sorted(self.blocks.items()):
            y = self.clean[b] if self.attacked[b[0]] else y
            out[(b[0], b[1], content_digest(x, y))] = (x, y)
        return out

    def _payload(self, robots: Sequence[RobotState]) -> tuple[dict, Payload | None]:
        """Every version sent under ``[fusion] attack``, and the suite's payload (or None)."""
        attack = self.scenario.fusion.attack
        bad = [i for i in range(len(robots)) if self.attacked[i]]
        if attack == "readings" or not bad:
            return {(b[0], b[1], content_digest(*v)): v for b, v in self.blocks.items()}, None
        truthful = self._truthful()
        honest = [i for i in range(len(robots)) if not self.attacked[i]]
        holdings, _ = self._replay(truthful, None)
        fu = self.scenario.fusion
        setting = Setting(self._received(truthful), holdings, bad, honest,
                          self.cache(robots[honest[0]].hyper), self.F, self.tau, fu.conviction,
                          np.random.default_rng([self.seed, FUSION_TAG, 1]))
        payload = craft(attack, setting)
        versions = {v: xy for v, xy in truthful.items() if v[0] not in bad}
        versions.update(payload.versions())
        return versions, payload

    # ------------------------------------------------------------------ the end
    def finish(self, robots: Sequence[RobotState], observer: Any = None, t: float = 0.0,
               attacked: Sequence[bool] | None = None) -> dict[str, Any]:
        """Fused maps of every honest robot, the baselines and the fusion record.

        ``attacked`` (for experiments) evaluates the fusion as if these robots had been the
        compromised ones, on the same paths and holdings: robots newly compromised send their
        readings plus the scenario's injection U(a, b) (fresh draws), robots no longer
        compromised send their clean readings. Robots' own maps are not changed.

        ``observer``, when it has ``on_fused_map``, receives every honest robot's fused map
        over all cells (:class:`~rmipp.sim.mission.observer.FusedMapObserver`).

        Returns
        -------
        dict
            ``per_robot``: per robot ``{"mae_fused", "rmse_fused", "smse_fused",
            "nlpd_fused"}`` (None for a compromised robot); ``baselines``: ``centralised_*``,
            ``naive_*``, ``pointwise_wmsr_*`` scores; ``record``: method, bytes per meeting and
            link, per-robot screening outcome, the attack.
        """
        if attacked is not None and list(attacked) != self.attacked:
            return self._counterfactual(list(map(bool, attacked)))._evaluate(robots, None, t)
        return self._evaluate(robots, observer, t)

    def _evaluate(self, robots: Sequence[RobotState], observer: Any, t: float
                  ) -> dict[str, Any]:
        """:meth:`finish` for the compromised robots of this state."""
        n = len(robots)
        report = getattr(observer, "on_fused_map", None)
        honest = [i for i in range(n) if not self.attacked[i]]
        versions, payload = self._payload(robots)
        holdings, meetings = self._replay(versions, payload.sends if payload else None)
        received = self._received(versions)
        per_robot: list[dict[str, float] | None] = [None] * n
        screens: list[dict[str, Any] | None] = [None] * n
        naive_scores = []
        for i in honest:
            start = _rounded(robots[i].hyper)
            naive = self._fused_map(sorted(holdings[i], key=version_order), versions, start)
            naive_scores.append(map_scores(naive[0][self.free], naive[1][self.free], self.truth))
            if self.method == "naive":
                mean, var = naive
                info = {"accepted": sorted({int(v[0]) for v in holdings[i]} - {i})}
            else:
                mean, var, info = self._resilient(i, robots[i], holdings[i], received)
            if callable(report):
                report(t=t, robot=i, mean=mean.copy(), variance=var.copy())
            scores = map_scores(mean[self.free], var[self.free], self.truth)
            per_robot[i] = scores.as_dict("_fused")
            screens[i] = info
        central = self._fused_map(sorted(self._truthful_honest(), key=version_order),
                                  self._truthful_honest(),
                                  _rounded(robots[honest[0]].hyper) if honest else None)
        baselines = {f"centralised_{k}": v for k, v in
                     map_scores(central[0][self.free], central[1][self.free], self.truth)
                     .as_dict().items()}
        baselines.update(_mean_scores("naive", naive_scores))
        union = self.unions[-1][1] if self.unions else np.ones((n, n), bool)
        baselines.update(_mean_scores("pointwise_wmsr", self._pointwise(robots, union, honest)))
        record = {
            "method": self.method,
            "threshold": self.tau,
            "attack": self.scenario.fusion.attack,
            "meetings": meetings,
            "total_bytes": int(sum(m["total_bytes"] for m in meetings)),
            "robots": screens,
            "information": self._information(),
        }
        if payload is not None:
            record["adversary"] = payload.info
        return {"per_robot": per_robot, "baselines": baselines, "record": record}

    def _resilient(self, i: int, robot: RobotState, held: set[Version], received: Received
                   ) -> tuple[NDArray, NDArray, dict[str, Any]]:
        """Robot i's screening, proposal and trimmed-hull clip (module docstring)."""
        fu = self.scenario.fusion
        view = view_of(i, held, received)
        result = screen_robot(self.cache(robot.hyper), view, self.F, self.tau, fu.conviction)
        chosen = [v for j in (i, *result.accepted) for v in view.chosen.get(j, [])]
        mean, var = self._fused_map(chosen, received.versions, _rounded(robot.hyper))
        clipped = np.zeros(mean.size, dtype=bool)
        if result.budget > 0:
            own = self._single(view.anchor, None, robot.hyper)
            maps = [self._single(view.anchor, view.peers.get(j), robot.hyper)
                    for j in range(len(self.attacked)) if j != i and j not in result.convicted]
            mean, var, clipped = clip_to_hull(mean, var, own, np.array(maps), result.budget)
        info = {"accepted": [int(k) for k in result.accepted],
                "removed": [int(k) for k in result.removed],
                "disputed": [int(k) for k in result.disputed],
                "convicted": [int(k) for k in result.convicted],
                "budget": int(result.budget),
                "worst_statistic": float(result.worst),
                "clipped": float(np.mean(clipped[self.free]))}
        return mean, var, info

    def _single(self, anchor: list[Source], peer: Source | None, hyper: Hyperparameters
                ) -> NDArray[np.float64]:
        """The GP mean at every cell of ``anchor`` and one ``peer`` (none: the own map) under
        ``hyper`` (memoised by content)."""
        sources = [*anchor, *([peer] if peer is not None and peer.size else [])]
        x = np.concatenate([s.x for s in sources])
        y = np.concatenate([s.y for s in sources])
        key = ("single", hashlib.sha256(x.tobytes() + y.tobytes()).hexdigest(),
               tuple(hyper.as_array()))
        if key not in self._memo:
            self._memo[key] = condition(x, y, hyper).predict(self.centres, return_var=False)
        return self._memo[key]

    def _truthful_honest(self) -> dict[Version, tuple[NDArray, NDArray]]:
        return {v: xy for v, xy in self._truthful().items() if not self.attacked[v[0]]}

    def _counterfactual(self, attacked: list[bool]) -> TeamFusion:
        """A copy of this fusion state with other compromised robots (see :meth:`finish`)."""
        other = copy.copy(self)
        other.attacked = attacked
        other._caches = {}
        rng = np.random.default_rng([self.seed, FUSION_TAG, 2])
        low, high = self.scenario.attack.injection
        blocks = {}
        for b, (x, y) in sorted(self.blocks.items()):
            clean = self.clean[b]
            if attacked[b[0]]:  # keep a mission attacker's own injection, draw a new one's
                y = y if self.attacked[b[0]] else clean + rng.uniform(low, high, clean.shape)
            else:
                y = clean
            blocks[b] = (x, y)
        other.blocks = blocks
        return other

    # ------------------------------------------------------------------ maps
    def cache(self, hyper: Hyperparameters) -> GainCache:
        """Gains under the screening model: ``hyper`` rounded, its noise scaled by
        ``[fusion] noise_factor`` (readings are tagged with estimated positions)."""
        key = _rounded(hyper.replace(noise=hyper.noise * self.scenario.fusion.noise_factor))
        if key not in self._caches:
            self._caches[key] = GainCache(self.cells, key)
        return self._caches[key]

    def _fused_map(self, chosen: Sequence[Version], versions: dict[Version, tuple],
                   start: Hyperparameters | None,
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The GP of the pilot readings and the ``chosen`` versions at every cell,
        hyperparameters fitted to them (memoised).

        The fit starts from ``start`` (the robot's consensus hyperparameters, rounded, so that
        robots that agree start alike; the centralised baseline starts from the first honest
        robot's) without random restarts; None starts from the scenario's prior with its
        restarts. Versions are stacked by originator then meeting, after the pilot readings: the
        same order as the centralised baseline, so equal sets give equal maps.
        """
        order = sorted(chosen, key=version_order)
        key = ("fit", tuple(order), start)
        if key in self._memo:
            return self._memo[key]
        x = np.concatenate([self.pilot[0], *(versions[v][0] for v in order)])
        y = np.concatenate([self.pilot[1], *(versions[v][1] for v in order)])
        kn = self.scenario.knowledge
        prior = Hyperparameters(kn.prior_signal, kn.prior_length, kn.prior_noise)
        fit = fit_hyperparameters(
            x, y, initial=prior if start is None else start.replace(noise=prior.noise),
            restarts=kn.fit_restarts if start is None else 0, fit_noise=kn.fit_noise,
            seed=np.random.default_rng([self.seed, FUSION_TAG]),
        )
        mean, var = condition(x, y, fit.hyper).predict(self.centres, return_var=True)
        self._memo[key] = (mean, var)
        return mean, var

    def _pointwise(self, robots: Sequence[RobotState], union: NDArray[np.bool_],
                   honest: list[int]) -> list:
        """Per-location W-MSR on the robots' own maps over the final meeting's graph."""
        key = ("pointwise", tuple(self.attacked))
        if key in self._memo:
            return self._memo[key]
        maps = [condition(*r.data(), r.hyper).predict(self.cells, return_var=True)
                for r in robots]
        means = np.array([m for m, _ in maps])
        variances = np.array([v for _, v in maps])
        mu, var = pointwise_wmsr(means, variances, union, self.F, attacked=self.attacked,
                                 iterations=self.scenario.consensus.iterations)
        self._memo[key] = [map_scores(mu[i], var[i], self.truth) for i in honest]
        return self._memo[key]

    def _information(self) -> float | None:
        """Mutual information (nats) between the field and readings at every cell the team
        planned to sense, under the scenario's prior hyperparameters (Krause et al. 2008, eq.
        3: 1/2 log det(I + K_AA / sigma^2)); None before any plan. The price of redundancy."""
        if not self.plans:
            return None
        cells = np.unique(np.concatenate(list(self.plans.values())), axis=0)
        kn = self.scenario.knowledge
        k = se_kernel(cells, cells, kn.prior_signal, kn.prior_length)
        k = np.eye(len(cells)) + k / kn.prior_noise**2
        return float(0.5 * np.linalg.slogdet(k)[1])


class _OffsetRecorder:
    """``injection.corrupt`` that also keeps the offsets it adds, per robot, in ``store``.

    An object rather than a closure: a deep copy of the mission (:mod:`rmipp.sim.mission.fork`)
    then records into the copy's own injection and store.
    """

    def __init__(self, corrupt: Any, store: dict[int, list[NDArray]], robot: int) -> None:
        self.corrupt, self.store, self.robot = corrupt, store, robot

    def __call__(self, values: Any) -> NDArray[np.float64]:
        out = self.corrupt(values)
        self.store.setdefault(self.robot, []).append(out - np.asarray(values, dtype=float))
        return out


def start_fusion(scenario: Scenario, seed: int, attacked: list[bool],
                 robots: Sequence[RobotState], centres: NDArray[np.float64],
                 free: NDArray[np.intp], field_value: Any,
                 injections: dict[int, Any] | None = None) -> TeamFusion | None:
    """The mission's :class:`TeamFusion`, or None when ``[fusion] method = "none"``.

    ``injections``: the compromised robots' false-data injections, whose offsets are kept
    (their draws are unchanged) for the suite and counterfactual evaluations.
    """
    if scenario.fusion.method == "none":
        return None
    pilot = (np.asarray(robots[0].positions[0]), np.asarray(robots[0].values[0]))
    cells = np.asarray(centres)[free]
    return TeamFusion(scenario, seed, list(attacked), pilot, np.asarray(centres),
                      np.asarray(free), field_value(cells), field_value,
                      dict(injections or {}))


def _mean_scores(prefix: str, scores: list) -> dict[str, float]:
    if not scores:
        return {}
    keys = scores[0].as_dict().keys()
    return {f"{prefix}_{k}": float(np.mean([s.as_dict()[k] for s in scores])) for k in keys}
