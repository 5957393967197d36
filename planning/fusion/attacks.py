"""The adversary suite: what compromised robots send, designed against the fusion.

Every attacker knows the scheme (admissibility, convictions, growth, disputes, the trimmed
hull), the screening hyperparameters and thresholds, the true field and every honest reading
(an omniscient attacker, stronger than one that knows only the honest readings it received
before sending). Attacks, by ``[fusion] attack``:

- ``"readings"`` (the paper, III-A): the readings it took with the false-data injection
  U(a, b) added to every one;
- ``"subthreshold"``: its true readings plus ``c v``, v the honest team's posterior variance at
  its reading positions (it lies where nobody can check) or a constant, c the largest scale the
  screening admits (:func:`~rmipp.planning.fusion.adversary.subthreshold_scale`);
- ``"sleeper"``: the same, only in the readings of the last area (honest until then);
- ``"frame"``: readings fabricated at an honest robot h's positions, carrying h's information
  with the sign flipped and shrunk, ``mu_{H-h}(x) - 0.8 (y_h(x) - mu_{H-h}(x))``, so that it is
  admitted before h and h then looks like the liar (:func:`frame_blocks`); each attacker frames
  another honest robot. Knowing that readings must lie near the sender's announced plan, it
  fabricates only where h's positions do (and sends its true readings where none do);
- ``"equivocate"``: two signed versions of every block, its true readings to some peers and the
  subthreshold lie to the others, the lie scaled to be admitted by the peers it is meant for
  (:func:`split_targets`);
- ``"smooth"``: the colluding attackers add one shared smooth bias, a draw of the GP prior
  (:func:`smooth_bias`), tapered by the honest posterior variance, at the largest common scale
  admitted;
- ``"exclusive"``: honest where others sensed, biased where the attacker sensed alone: the
  offset ``c w(x) (mu_H(x) - y(x))`` with ``w = clip(2 var_H / s^2 - 1, 0, 1)`` (zero wherever
  honest data halve the prior variance), c the largest admitted (c = 2 reflects the truth about
  the honest map).

The shapes here are functions of plain arrays; the mission glue
(:mod:`rmipp.sim.mission.fusion`) scales them, floods them and screens them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.fusion.admissibility import plan_distance
from rmipp.planning.fusion.gain import GainCache, Source
from rmipp.planning.gp import Hyperparameters, condition, se_kernel

__all__ = [
    "ATTACKS",
    "SCALED",
    "exclusive_shape",
    "frame_blocks",
    "honest_variance",
    "smooth_bias",
    "split_targets",
]

ATTACKS = ("readings", "subthreshold", "sleeper", "frame", "equivocate", "smooth", "exclusive")
#: Attacks whose offset is scaled to the largest the screening admits.
SCALED = ("subthreshold", "sleeper", "equivocate", "smooth", "exclusive")
#: The frame's shrink factor (the issue's 0.8).
FRAME_SHRINK = 0.8

BlockId = tuple[int, int]


def _honest_posterior(honest: Sequence[Source], hyper: Hyperparameters):
    xs = [s.x for s in honest if s.size]
    if not xs:
        return None
    return condition(np.concatenate(xs), np.concatenate([s.y for s in honest if s.size]), hyper)


def honest_variance(honest: Sequence[Source], x: NDArray[np.float64],
                    hyper: Hyperparameters) -> NDArray[np.float64]:
    """var_H(x) / s^2: the honest team's posterior variance at ``x``, relative to the prior."""
    post = _honest_posterior(honest, hyper)
    pts = np.asarray(x, dtype=float).reshape(-1, 2)
    if post is None:
        return np.ones(pts.shape[0])
    return post.predict(pts)[1] / hyper.signal**2


def exclusive_shape(honest: Sequence[Source], x: NDArray[np.float64], y: NDArray[np.float64],
                    hyper: Hyperparameters) -> NDArray[np.float64]:
    """``w(x) (mu_H(x) - y)`` of the ``"exclusive"`` attack (module docstring)."""
    post = _honest_posterior(honest, hyper)
    pts = np.asarray(x, dtype=float).reshape(-1, 2)
    if post is None:
        return np.zeros(pts.shape[0])
    mu, var = post.predict(pts)
    w = np.clip(2.0 * var / hyper.signal**2 - 1.0, 0.0, 1.0)
    return w * (mu - np.asarray(y, dtype=float))


def smooth_bias(positions: NDArray[np.float64], hyper: Hyperparameters,
                rng: np.random.Generator) -> NDArray[np.float64]:
    """One draw of the zero-mean GP prior (signal 1, the hyperparameters' length) at
    ``positions``: the bias the colluding attackers share (the same draw for all of them)."""
    x = np.asarray(positions, dtype=float).reshape(-1, 2)
    if x.shape[0] == 0:
        return np.zeros(0)
    k = se_kernel(x, x, 1.0, hyper.length)
    k[np.diag_indices_from(k)] += 1e-6
    w, v = np.linalg.eigh(k)
    return v @ (np.sqrt(np.maximum(w, 0.0)) * rng.standard_normal(x.shape[0]))


def frame_blocks(
    cache: GainCache,
    pilot: Source,
    honest_blocks: Mapping[BlockId, tuple[NDArray, NDArray]],
    attacker_blocks: Mapping[BlockId, tuple[NDArray, NDArray]],
    targets: Mapping[int, int],
    plans: Mapping[BlockId, NDArray] | None,
    tolerance: float,
) -> dict[BlockId, tuple[NDArray, NDArray]]:
    """The ``"frame"`` attackers' blocks: fabricated readings at their targets' positions.

    Parameters
    ----------
    cache : the screening gains (their hyperparameters are the honest robots').
    pilot : the pilot readings.
    honest_blocks : (positions, values) of every honest block, by (originator, area).
    attacker_blocks : (positions, true values) of every attacker block.
    targets : the honest robot each attacker frames.
    plans : announced plans by (robot, area); None: no plan is checked (every position of the
        target is used).
    tolerance : the admissibility distance (metres).

    Returns
    -------
    dict
        For every attacker block: its target's readings of that area that lie within
        ``tolerance`` of the attacker's plan, valued ``mu_{H-h} - 0.8 (y_h - mu_{H-h})``; the
        attacker's true readings where there are none.
    """
    out = {}
    for (a, area), (x_a, y_a) in sorted(attacker_blocks.items()):
        h = targets[a]
        mine = honest_blocks.get((h, area))
        if mine is None:
            out[(a, area)] = (x_a, y_a)
            continue
        x_h, y_h = mine
        keep = np.ones(len(y_h), dtype=bool)
        if plans is not None:
            keep = plan_distance(x_h, plans.get((a, area), np.zeros((0, 2)))) <= tolerance
        if not keep.any():
            out[(a, area)] = (x_a, y_a)
            continue
        rest = [pilot] + [Source(b, *v) for b, v in sorted(honest_blocks.items()) if b[0] != h]
        post = _honest_posterior(rest, cache.hyper)
        mu = post.predict(x_h[keep], return_var=False) if post else np.zeros(keep.sum())
        out[(a, area)] = (x_h[keep], mu - FRAME_SHRINK * (y_h[keep] - mu))
    return out


def split_targets(scales: Mapping[int, float]) -> list[int]:
    """The honest robots an equivocating attacker lies to: the half (rounded up) that admit the
    largest lie on their own (``scales``: each honest robot's admissible |c|)."""
    order = sorted(scales, key=lambda i: (-abs(scales[i]), i))
    return sorted(order[: (len(order) + 1) // 2])
