"""Map fusion in the mission: blocks of readings exchanged at every meeting, fused maps at the end.

The mission glue of :mod:`rmipp.planning.fusion` (the design and its bound: ``docs/fusion.md``).
At every meeting each robot wraps the readings it took in the area into a signed block; the
blocks flood over the meeting's communication graph (the union of the realised rounds), honest
robots relaying everything, compromised ones only their own (:func:`~rmipp.planning.fusion.flood`);
the bytes on every link go into the record. At the end every honest robot builds its fused map
from the blocks it holds:

- ``"naive"``: the GP of the pilot readings, its own and every block it holds;
- ``"resilient"``: the same after the leave-up-to-F-out screening
  (:func:`~rmipp.planning.fusion.screen`, with the robot's consensus hyperparameters).

The fused map's hyperparameters are fitted to the fused data exactly as the centralised baseline
fits its own (same start, same restarts, same seed), so that with nobody attacking and perfect
links the fused map *is* the centralised honest GP. The baselines of the record:

- ``centralised_*``: one GP of all honest robots' readings and the pilot readings, fitted to them;
- ``naive_*``: mean over the honest robots of naive pooling;
- ``pointwise_wmsr_*``: mean over the honest robots of per-location W-MSR on the robots' own
  maps (:func:`~rmipp.planning.fusion.pointwise_wmsr`), the baseline that fails.

Fusion never changes what the robots do (paths, consensus): the paper's numbers stay the same,
and with ``method = "none"`` nothing of this runs.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.fusion import (
    GainCache,
    Source,
    flood,
    pointwise_wmsr,
    screen,
    subthreshold_scale,
)
from rmipp.planning.fusion.adversary import SHAPES, attack_shape
from rmipp.planning.fusion.exchange import block_bytes
from rmipp.planning.fusion.screening import EPS
from rmipp.planning.gp import Hyperparameters, condition, fit_hyperparameters
from rmipp.planning.scores import map_scores
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.mission.setup import RobotState

__all__ = ["FUSION_TAG", "TeamFusion", "start_fusion"]

log = logging.getLogger(__name__)

#: Mixed into the mission seed for the fusion's own streams (fits, the adversary's noise).
FUSION_TAG = 0xF05E

Block = tuple[int, int]  # (originator, meeting)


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
    holdings: list[set[Block]] = field(default_factory=list)
    seen: list[int] = field(default_factory=list)
    meetings: list[dict[str, Any]] = field(default_factory=list)
    _caches: dict[Hyperparameters, GainCache] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.attacked)
        self.holdings = [set() for _ in range(n)]
        self.seen = [1] * n  # RobotState.positions[0] is the pilot survey
        self.method = self.scenario.fusion.method
        self.F = self.scenario.consensus.F
        self.tau = self.scenario.fusion.threshold
        self.cells = self.centres[self.free]
        self.union: NDArray[np.bool_] | None = None
        self._offsets: dict[int, list[NDArray]] = {}
        for i, injection in self.injections.items():
            self._watch(i, injection)

    def _watch(self, robot: int, injection: Any) -> None:
        """Keep the offsets a false-data injection adds (same draws, same values), so that the
        compromised robots' clean readings are known for counterfactual evaluations
        (:meth:`finish` with ``attacked``)."""
        injection.corrupt = _OffsetRecorder(injection.corrupt, self._offsets, robot)

    # ------------------------------------------------------------------ meetings
    def on_meeting(self, area: int, robots: Sequence[RobotState], union: NDArray[np.bool_]) -> None:
        """Wrap every robot's new readings into a block and flood the blocks over ``union``."""
        self.union = np.asarray(union, dtype=bool)
        for i, robot in enumerate(robots):
            new_x, new_y = robot.positions[self.seen[i]:], robot.values[self.seen[i]:]
            self.seen[i] = len(robot.positions)
            offsets = self._offsets.pop(i, [])
            if new_x:
                y = np.concatenate(new_y)
                self.blocks[(i, area)] = (np.concatenate(new_x), y)
                self.clean[(i, area)] = y - np.concatenate(offsets) if offsets else y
                self.holdings[i].add((i, area))
        sizes = {b: block_bytes(len(v[1])) for b, v in self.blocks.items()}
        origin = {b: b[0] for b in self.blocks}
        honest = ~np.asarray(self.attacked, dtype=bool)
        self.holdings, link = flood(self.holdings, union, sizes, origin, relays=honest)
        self.meetings.append({
            "area": int(area),
            "link_bytes": link.tolist(),
            "total_bytes": int(link.sum()),
            "blocks_held": [len(h) for h in self.holdings],
        })

    # ------------------------------------------------------------------ sources
    def cache(self, hyper: Hyperparameters) -> GainCache:
        """Gains under the screening model: ``hyper`` rounded, its noise scaled by
        ``[fusion] noise_factor`` (readings are tagged with estimated positions)."""
        key = _rounded(hyper.replace(noise=hyper.noise * self.scenario.fusion.noise_factor))
        if key not in self._caches:
            self._caches[key] = GainCache(self.cells, key)
        return self._caches[key]

    def _peer_sources(self, i: int, values: dict[Block, NDArray] | None = None
                      ) -> dict[int, Source]:
        """Robot i's view of its peers: one source per originator from the blocks it holds."""
        by_origin: dict[int, list[Block]] = {}
        for b in sorted(self.holdings[i]):
            if b[0] != i:
                by_origin.setdefault(b[0], []).append(b)
        out = {}
        for j, bs in by_origin.items():
            x = np.concatenate([self.blocks[b][0] for b in bs])
            y = np.concatenate([(values or {}).get(b, self.blocks[b][1]) for b in bs])
            out[j] = Source(j, x, y, version=hash(tuple(bs)))
        return out

    def _anchor(self, i: int, robot: RobotState) -> list[Source]:
        bs = [b for b in sorted(self.holdings[i]) if b[0] == i]
        x = np.concatenate([self.blocks[b][0] for b in bs]) if bs else np.zeros((0, 2))
        y = np.concatenate([self.blocks[b][1] for b in bs]) if bs else np.zeros(0)
        return [Source("pilot", *self.pilot), Source(i, x, y, version=hash(tuple(bs)))]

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
            link, per-robot screening outcome, the adversary.
        """
        if attacked is not None and list(attacked) != self.attacked:
            return self._counterfactual(list(map(bool, attacked)))._evaluate(robots, None, t)
        return self._evaluate(robots, observer, t)

    def _evaluate(self, robots: Sequence[RobotState], observer: Any, t: float
                  ) -> dict[str, Any]:
        """:meth:`finish` for the compromised robots of this state."""
        n = len(robots)
        union = self.union if self.union is not None else np.ones((n, n), bool)
        report = getattr(observer, "on_fused_map", None)
        honest = [i for i in range(n) if not self.attacked[i]]
        attack_info = self._craft(robots) if self.scenario.fusion.attack != "readings" else None
        sent = attack_info.pop("values") if attack_info else {}
        self._fits: dict[tuple, tuple[NDArray, NDArray]] = {}
        per_robot: list[dict[str, float] | None] = [None] * n
        screens: list[dict[str, Any] | None] = [None] * n
        naive_scores = []
        for i in honest:
            held = sorted(self.holdings[i])
            start = _rounded(robots[i].hyper)
            naive = self._fused_map(held, sent, start)
            naive_scores.append(map_scores(naive[0][self.free], naive[1][self.free], self.truth))
            if self.method == "naive":
                chosen, info = held, {"accepted": sorted({b[0] for b in held} - {i})}
            else:
                result = screen(self.cache(robots[i].hyper), self._anchor(i, robots[i]),
                                self._peer_sources(i, sent), self.F, self.tau,)
                chosen = [b for b in held if b[0] == i or b[0] in result.accepted]
                info = {"accepted": [int(k) for k in result.accepted],
                        "removed": [int(k) for k in result.removed],
                        "worst_statistic": float(result.worst)}
            mean, var = self._fused_map(chosen, sent, start)
            if callable(report):
                report(t=t, robot=i, mean=mean.copy(), variance=var.copy())
            scores = map_scores(mean[self.free], var[self.free], self.truth)
            per_robot[i] = {k: v for k, v in scores.as_dict("_fused").items()}
            screens[i] = info
        baselines = {}
        central = self._fused_map([b for b in sorted(self.blocks) if not self.attacked[b[0]]], {},
                                  _rounded(robots[honest[0]].hyper) if honest else None)
        baselines.update(map_scores(central[0][self.free], central[1][self.free],
                                    self.truth).as_dict().items())
        baselines = {f"centralised_{k}": v for k, v in baselines.items()}
        baselines.update(_mean_scores("naive", naive_scores))
        baselines.update(_mean_scores("pointwise_wmsr", self._pointwise(robots, union, honest)))
        record = {
            "method": self.method,
            "threshold": self.tau,
            "attack": self.scenario.fusion.attack,
            "meetings": self.meetings,
            "total_bytes": int(sum(m["total_bytes"] for m in self.meetings)),
            "robots": screens,
        }
        if attack_info is not None:
            record["adversary"] = attack_info
        return {"per_robot": per_robot, "baselines": baselines, "record": record}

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

    def _fused_map(self, blocks: Sequence[Block], sent: dict[Block, NDArray],
                   start: Hyperparameters | None,
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The GP of the pilot readings and ``blocks`` at every cell, hyperparameters fitted to
        them (memoised).

        The fit starts from ``start`` (the robot's consensus hyperparameters, rounded, so that
        robots that agree start alike; the centralised baseline starts from the first honest
        robot's) without random restarts; None starts from the scenario's prior with its
        restarts. Blocks are stacked by originator then meeting, after the pilot readings: the same
        order as the centralised baseline, so equal block sets give equal maps.
        """
        key = (tuple(sorted(blocks)), tuple(sorted(b for b in blocks if b in sent)), start)
        if key in self._fits:
            return self._fits[key]
        order = sorted(blocks)
        x = np.concatenate([self.pilot[0], *(self.blocks[b][0] for b in order)])
        y = np.concatenate([self.pilot[1], *(sent.get(b, self.blocks[b][1]) for b in order)])
        kn = self.scenario.knowledge
        prior = Hyperparameters(kn.prior_signal, kn.prior_length, kn.prior_noise)
        fit = fit_hyperparameters(
            x, y, initial=prior if start is None else start.replace(noise=prior.noise),
            restarts=kn.fit_restarts if start is None else 0, fit_noise=kn.fit_noise,
            seed=np.random.default_rng([self.seed, FUSION_TAG]),
        )
        mean, var = condition(x, y, fit.hyper).predict(self.centres, return_var=True)
        self._fits[key] = (mean, var)
        return mean, var

    def _pointwise(self, robots: Sequence[RobotState], union: NDArray[np.bool_],
                   honest: list[int]) -> list:
        """Per-location W-MSR on the robots' own maps over the final meeting's graph."""
        maps = [condition(*r.data(), r.hyper).predict(self.cells, return_var=True)
                for r in robots]
        means = np.array([m for m, _ in maps])
        variances = np.array([v for _, v in maps])
        mu, var = pointwise_wmsr(means, variances, union, self.F, attacked=self.attacked,
                                 iterations=self.scenario.consensus.iterations)
        return [map_scores(mu[i], var[i], self.truth) for i in honest]

    # ------------------------------------------------------------------ the designed adversary
    def _craft(self, robots: Sequence[RobotState]) -> dict[str, Any]:
        """The attackers' blocks under ``attack = "subthreshold" | "sleeper"``.

        Every attacker reports the truth at its tagged positions (plus sensor noise) plus the
        largest offset that no honest robot's screening removes
        (:func:`~rmipp.planning.fusion.subthreshold_scale`), in the shape that moves the honest
        fused maps most. The sleeper puts it only in its last block.
        """
        rng = np.random.default_rng([self.seed, FUSION_TAG, 1])
        noise = self.scenario.field.noise
        bad = [i for i in range(len(robots)) if self.attacked[i]]
        honest = [i for i in range(len(robots)) if not self.attacked[i]]
        base = {b: self.field_value(v[0]) + noise * rng.standard_normal(len(v[1]))
                for b, v in sorted(self.blocks.items()) if b[0] in bad}
        last = max((b[1] for b in self.blocks), default=0)
        sleeper = self.scenario.fusion.attack == "sleeper"
        # the screening hyperparameters of the first honest robot (all agree after W-MSR)
        cache = self.cache(robots[honest[0]].hyper)
        honest_sources = [Source("pilot", *self.pilot)] + [
            Source(b, *self.blocks[b]) for b in sorted(self.blocks) if b[0] in honest]
        best: dict[str, Any] = {"shift_rms": -1.0}
        for shape in SHAPES:
            direction = {}
            for b in base:
                v = attack_shape(shape, honest_sources, self.blocks[b][0], cache)
                direction[b] = v * 0.0 if sleeper and b[1] != last else v
            views = []
            for i in honest:
                peers = self._peer_sources(i, base)
                shape_by_key = {j: self._stack(j, i, direction) for j in bad if j in peers}
                views.append((self._anchor(i, robots[i]), peers, shape_by_key))
            c = subthreshold_scale(cache, views, bad, self.F, self.tau)
            c = float(np.clip(c, -1e3, 1e3))
            values = {b: base[b] + c * direction[b] for b in base}
            shifts, ratios = [], []
            for i in honest:
                anchor = self._anchor(i, robots[i])
                lied = screen(cache, anchor, self._peer_sources(i, values), self.F, self.tau)
                truthful = screen(cache, anchor, self._peer_sources(i, base), self.F, self.tau)
                d = lied.mean - truthful.mean
                shifts.append(float(np.sqrt(np.mean(d**2))))
                hon = [anchor[0], anchor[1], *(s for k, s in self._peer_sources(i).items()
                                                if k in lied.accepted and k not in bad)]
                var_h = cache.gain(hon).variance
                bound = self.tau * np.sqrt(np.maximum(var_h - lied.variance, 0.0)
                                           + EPS * cache.hyper.signal**2)
                dev = np.abs(lied.mean - cache.gain(hon).mean(
                    cache.stack(cache.gain(hon), {s.key: s.y for s in hon})))
                ratios.append(float(np.max(dev / bound)))
            rms = float(np.mean(shifts))
            if rms > best["shift_rms"]:
                best = {"shape": shape, "scale": c, "shift_rms": rms,
                        "shift_max_rms": float(np.max(shifts)),
                        "bound_ratio_max": float(np.max(ratios)), "values": values}
        return best

    def _stack(self, j: int, i: int, values: dict[Block, NDArray]) -> NDArray[np.float64]:
        """Attacker j's values over the blocks robot i holds, in the order of its source."""
        bs = sorted(b for b in self.holdings[i] if b[0] == j)
        return np.concatenate([values[b] for b in bs]) if bs else np.zeros(0)


class _OffsetRecorder:
    """``injection.corrupt`` that also keeps the offsets it adds, per robot, in ``store``.

    An object rather than a closure: a deep copy of the mission (:mod:`rmipp.sim.mission.fork`)
    then records into the copy's own injection and store.
    """

    def __init__(self, corrupt: Any, store: dict[int, list[NDArray]], robot: int) -> None:
        self.corrupt, self.store, self.robot = corrupt, store, robot

    def __call__(self, values: Any, positions: Any = None) -> NDArray[np.float64]:
        out = self.corrupt(values, positions)
        self.store.setdefault(self.robot, []).append(out - np.asarray(values, dtype=float))
        return out


def start_fusion(scenario: Scenario, seed: int, attacked: list[bool],
                 robots: Sequence[RobotState], centres: NDArray[np.float64],
                 free: NDArray[np.intp], field_value: Any,
                 injections: dict[int, Any] | None = None) -> TeamFusion | None:
    """The mission's :class:`TeamFusion`, or None when ``[fusion] method = "none"``.

    ``injections``: the compromised robots' false-data injections, whose offsets are kept
    (their draws are unchanged) for counterfactual evaluations.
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

