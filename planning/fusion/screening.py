"""Resilient fusion by a leave-up-to-F-out influence test (the scheme of this project).

Robot i trusts its own readings and the pilot readings (the *anchor*); it holds the readings its
peers sent (relayed, signed, so a relay can drop but not alter them). Every peer may be one of at
most F attackers (F-total model, LeBlanc et al. 2013), and what an attacker sends is arbitrary.

The test. For a set of sources R and an extra set B, let mu_R, var_R be the GP posterior of R at
the cells and mu_RB, var_RB that of R and B together. Under the GP model with the agreed
hyperparameters, when B is honest,

    D_B(x) = mu_RB(x) - mu_R(x)  ~  N(0, var_R(x) - var_RB(x))

(law of total variance: the change of the posterior mean when B is added has exactly the
variance it removes; R&W 2006, eq. 2.23 applied in two stages). The influence statistic is

    z_B = max_x |D_B(x)| / sqrt(var_R(x) - var_RB(x) + eps s^2),

which is about 3 to 4 for honest data on a few hundred cells, and large for data that disagree
with what the others observed (the paper's attacker shifts every reading by 2-4, tens of posterior
standard deviations wherever anyone else has sensed). It is a cross-check of a peer's map against
one's own readings and everybody else's: the part of B's map that R can predict must agree with
R; the part R cannot predict (var_R near the prior) is allowed to move by about its own
standard deviation only.

The screening, in two phases.

1. Growth from the trusted anchor: A = anchor; repeatedly admit the peer j with the smallest
   z_{j} against A, if it is at most tau; stop when no remaining peer passes. A peer is always
   judged against data that is honest or already shown consistent with honest data, so an
   attacker cannot frame an honest peer whose readings contradict its own (a leave-one-out test
   against everybody else can: where the attacker's and an honest peer's paths overlap, each
   looks wrong to a majority that contains the other).
2. The guard: compute z_B for every subset B of the admitted peers with 1 <= |B| <= F, against
   R = anchor + admitted - B; while some z_B > tau, remove from the worst subset the member with
   the largest single-peer statistic. Subsets (not only single peers) are needed because up to F
   attackers may collude and each mask the other's lie; the guard is what the bound rests on.

The fused map is the GP posterior of the anchor and the accepted peers.

The bound. When the screening stops, every subset of at most F accepted peers passes, so in
particular the set B* of accepted attackers (|B*| <= F) does: with H = anchor + accepted - B*,
which holds honest data only,

    |mu_fused(x) - mu_H(x)| <= tau sqrt(var_H(x) - var_fused(x) + eps s^2)
                            <= tau sqrt(var_H(x) + eps s^2)

at every cell x, whatever the attackers sent. Where the honest data pin the field down (small
var_H) an accepted attacker can move the fused map by almost nothing; where no honest robot has
sensed it can move it by at most tau posterior standard deviations of the honest map, which is
the price of using honest peers' exclusive readings at all (an unverifiable region is
unverifiable for attacker and honest peer alike). The bound holds for every honest robot's
fused map with the hyperparameters used to screen.

References
----------
M. P. Deisenroth and J. W. Ng, "Distributed Gaussian processes", ICML 2015 (experts' local
posteriors and their precisions, the robust BCM's variance-difference weights, which
var_R - var_RB plays here). H. J. LeBlanc et al., "Resilient asymptotic consensus in robust
networks", IEEE JSAC 2013 (F-total model; trimming up to F values). Yang et al., "Whom to trust?
Elective learning for distributed GP regression", AAMAS 2024 (a robot elects which peers'
predictions to use by checking them against its own data).
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.fusion.gain import GainCache, Source

__all__ = ["EPS", "Screening", "influence", "screen"]

log = logging.getLogger(__name__)

#: Floor of the variance difference, relative to s^2 (keeps 0/0 away where B adds nothing).
EPS = 1e-6


def influence(
    cache: GainCache,
    rest: Sequence[Source],
    extra: Sequence[Source],
    values: Mapping[Hashable, NDArray[np.float64]] | None = None,
) -> NDArray[np.float64]:
    """Standardised change of the posterior mean at every cell when ``extra`` joins ``rest``.

    Parameters
    ----------
    cache : gains at the cells under the screening hyperparameters.
    rest, extra : the sources of R and of B.
    values : values by source key; default each source's own ``y``. (The adversary evaluates
        the same sources with other values.)

    Returns
    -------
    ndarray (cells,)
        ``|D_B(x)| / sqrt(var_R(x) - var_RB(x) + EPS s^2)`` (see the module docstring).
    """
    vals = values if values is not None else {s.key: s.y for s in [*rest, *extra]}
    g_rest = cache.gain(rest)
    g_all = cache.gain([*rest, *extra])
    d = g_all.mean(cache.stack(g_all, vals)) - g_rest.mean(cache.stack(g_rest, vals))
    spread = np.maximum(g_rest.variance - g_all.variance, 0.0) + EPS * cache.hyper.signal**2
    return np.abs(d) / np.sqrt(spread)


@dataclass(frozen=True)
class Screening:
    """Outcome of :func:`screen` at one robot.

    Attributes
    ----------
    accepted : peers whose readings enter the fused map, sorted.
    removed : peers removed, in the order they were removed.
    statistics : final z_B of every tested subset of accepted peers (tuple of keys -> z).
    worst : the largest final statistic (<= tau unless nothing was left to test).
    mean, variance : the fused map (anchor + accepted) at the cells.
    """

    accepted: tuple[Hashable, ...]
    removed: tuple[Hashable, ...]
    statistics: dict[tuple[Hashable, ...], float] = field(repr=False)
    worst: float
    mean: NDArray[np.float64] = field(repr=False)
    variance: NDArray[np.float64] = field(repr=False)


def _subsets(keys: Sequence[Hashable], F: int) -> list[tuple[Hashable, ...]]:
    return [c for size in range(1, F + 1) for c in itertools.combinations(keys, size)]


def screen(
    cache: GainCache,
    anchor: Sequence[Source],
    peers: Mapping[Hashable, Source],
    F: int,
    tau: float,
    values: Mapping[Hashable, NDArray[np.float64]] | None = None,
) -> Screening:
    """Leave-up-to-F-out screening of ``peers`` against ``anchor`` (module docstring).

    Parameters
    ----------
    cache : gains at the cells under the screening hyperparameters.
    anchor : the robot's own readings and the pilot readings (never removed).
    peers : one source per peer (all its readings so far).
    F : the most attackers tolerated (F-total); subsets of up to F peers are tested.
    tau : threshold on the influence statistic (> 0).
    values : optional values by key replacing the sources' own ``y``.

    Returns
    -------
    Screening

    Notes
    -----
    Growth evaluates at most p(p + 1) / 2 GP solves for p peers; each pass of the guard
    sum_{k<=F} C(p, k) subsets, each a GP solve on the remaining data (memoised in ``cache``).
    """
    if F < 0:
        raise ValueError(f"F={F!r}: expected a non-negative integer")
    if not tau > 0:
        raise ValueError(f"tau={tau!r}: expected a positive threshold")
    vals = dict(values) if values is not None else {}
    for s in [*anchor, *peers.values()]:
        vals.setdefault(s.key, s.y)
    waiting = sorted(peers, key=repr)
    accepted: list[Hashable] = []
    removed: list[Hashable] = []
    while waiting:  # phase 1: growth from the anchor
        base = [*anchor, *(peers[k] for k in accepted)]
        z = {k: float(influence(cache, base, [peers[k]], vals).max(initial=0.0))
             for k in waiting}
        best = min(z, key=z.__getitem__)
        if z[best] > tau:
            break
        accepted.append(best)
        waiting.remove(best)
    removed.extend(sorted(waiting, key=lambda k: -z[k]) if waiting else [])
    accepted.sort(key=repr)
    stats: dict[tuple[Hashable, ...], float] = {}
    while True:  # phase 2: the guard over subsets of up to F admitted peers
        stats = {}
        for subset in _subsets(accepted, min(F, len(accepted))):
            rest = [*anchor, *(peers[k] for k in accepted if k not in subset)]
            z = influence(cache, rest, [peers[k] for k in subset], vals)
            stats[subset] = float(z.max()) if z.size else 0.0
        if not stats:
            break
        worst = max(stats, key=stats.__getitem__)
        if stats[worst] <= tau:
            break
        # remove the member of the worst subset that is worst on its own
        single = {k: stats.get((k,), 0.0) for k in worst}
        drop = max(single, key=single.__getitem__)
        log.debug("screening: z%s = %.2f > %.2f, removing %r", worst, stats[worst], tau, drop)
        accepted.remove(drop)
        removed.append(drop)
    final = cache.gain([*anchor, *(peers[k] for k in accepted)])
    mean = final.mean(cache.stack(final, vals))
    return Screening(
        accepted=tuple(accepted),
        removed=tuple(removed),
        statistics=stats,
        worst=max(stats.values()) if stats else 0.0,
        mean=mean,
        variance=final.variance.copy(),
    )
