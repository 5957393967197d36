"""The screening of a robot's peers: convictions, growth from trusted data, disputes.

Robot i trusts its own readings and the pilot readings (the *anchor*); it holds the readings its
peers sent (relayed, signed, so a relay can drop but not alter them). Every peer may be one of at
most F attackers (F-total model, LeBlanc et al. 2013), and what an attacker sends is arbitrary.
The screening decides which peers' readings are *pooled* into the robot's proposal map; what the
fused map may take from that proposal is decided afterwards, cell by cell, by the trimmed hull of
:mod:`.hull`, which is what the guarantee rests on. The screening is there to make the proposal
good (to pool the honest peers and leave out the gross liars) and to convict what it can prove.

The test. For a set of sources R and an extra set B, let mu_R, var_R be the GP posterior of R at
the cells and mu_RB, var_RB that of R and B together. Under the GP model with the agreed
hyperparameters, when B is honest,

    D_B(x) = mu_RB(x) - mu_R(x)  ~  N(0, var_R(x) - var_RB(x))

(law of total variance: the change of the posterior mean when B is added has exactly the
variance it removes; R&W 2006, eq. 2.23 applied in two stages). The influence statistic is

    z_B = max_x |D_B(x)| / sqrt(var_R(x) - var_RB(x) + eps s^2),

which is about 2 to 3.5 for honest data on a few hundred cells, and large for data that disagree
with what the others observed (the paper's attacker shifts every reading by 2-4: 15-36 posterior
standard deviations against the anchor alone, measured on 36 paper missions).

The screening, in three steps, all polynomial in the number of peers p and independent of F:

1. *Conviction*: a peer whose z against the anchor alone exceeds ``conviction`` is faulty
   beyond reasonable doubt (the anchor is honest data; honest peers measured at most 3.4 against
   it, the paper's attacker at least 14.8). Together with the proofs of
   :mod:`.admissibility` (off-plan readings) and equivocation, convictions lower the number of
   attackers that can remain among the others, ``budget = max(0, F - convicted)``.
2. *Growth* from the anchor: A = anchor; repeatedly admit the peer j with the smallest z_j
   against A, if it is at most tau; stop when no remaining peer passes (p(p + 1) / 2 tests).
3. *Disputes*: a rejected candidate c may be honest and contradicted by an attacker admitted
   before it (an attacker that fabricates readings at c's positions, shrunk toward the others'
   map, passes first and then makes c look like the liar). For every rejected c and admitted a:
   if c passes against A - a and a then fails against A - a + c, the two contradict each other
   and the anchor cannot tell which one lies: a leaves the pool as well (at most p^2 tests).

The proposal is the GP posterior of the anchor and the peers still admitted.

References
----------
M. P. Deisenroth and J. W. Ng, "Distributed Gaussian processes", ICML 2015 (experts' local
posteriors and their precisions, the robust BCM's variance-difference weights, which
var_R - var_RB plays here). H. J. LeBlanc et al., "Resilient asymptotic consensus in robust
networks", IEEE JSAC 2013 (F-total model). Yang et al., "Whom to trust? Elective learning for
distributed GP regression", AAMAS 2024 (a robot elects which peers' predictions to use by
checking them against its own data).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Hashable, Iterable, Mapping, Sequence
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
    step = cache.conditional(rest, extra)  # no factorisation of rest + extra
    spread = step.reduction + EPS * cache.hyper.signal**2
    return np.abs(step.change(vals)) / np.sqrt(spread)


@dataclass(frozen=True)
class Screening:
    """Outcome of :func:`screen` at one robot.

    Attributes
    ----------
    accepted : peers whose readings are pooled into the proposal, sorted.
    removed : peers the growth rejected, the largest statistic first.
    disputed : admitted peers dropped because a rejected candidate contradicted them.
    convicted : peers proven faulty (given) or convicted by the statistic, sorted.
    statistics : z of every peer when last tested (against the anchor for the convicted).
    worst : the largest statistic among the accepted (0 if none).
    budget : attackers that may remain among the peers not convicted, ``max(0, F - convicted)``.
    mean, variance : the proposal (anchor + accepted) at the cells.
    """

    accepted: tuple[Hashable, ...]
    removed: tuple[Hashable, ...]
    disputed: tuple[Hashable, ...]
    convicted: tuple[Hashable, ...]
    statistics: dict[Hashable, float] = field(repr=False)
    worst: float
    budget: int
    mean: NDArray[np.float64] = field(repr=False)
    variance: NDArray[np.float64] = field(repr=False)


def _z(cache: GainCache, rest: Sequence[Source], extra: Sequence[Source],
       vals: Mapping[Hashable, NDArray[np.float64]]) -> float:
    return float(influence(cache, rest, extra, vals).max(initial=0.0))


def screen(
    cache: GainCache,
    anchor: Sequence[Source],
    peers: Mapping[Hashable, Source],
    F: int,
    tau: float,
    *,
    conviction: float = math.inf,
    convicted: Iterable[Hashable] = (),
    values: Mapping[Hashable, NDArray[np.float64]] | None = None,
) -> Screening:
    """Convictions, growth and disputes of ``peers`` against ``anchor`` (module docstring).

    Parameters
    ----------
    cache : gains at the cells under the screening hyperparameters.
    anchor : the robot's own readings and the pilot readings (never removed).
    peers : one source per peer not already proven faulty (all its readings so far).
    F : the most attackers tolerated (F-total).
    tau : threshold of the growth (> 0).
    conviction : threshold of the conviction against the anchor alone (>= tau; inf: none).
    convicted : peers already proven faulty (off-plan blocks, equivocation); they count
        against F and are not screened (leave them out of ``peers``).
    values : optional values by key replacing the sources' own ``y``.

    Returns
    -------
    Screening

    Notes
    -----
    At most p + p(p + 1) / 2 + 2 p^2 GP solves for p peers (memoised in ``cache``), whatever F.
    """
    if int(F) != F or F < 0:
        raise ValueError(f"F={F!r}: expected a non-negative integer")
    if not tau > 0:
        raise ValueError(f"tau={tau!r}: expected a positive threshold")
    if not conviction >= tau:
        raise ValueError(f"conviction={conviction!r}: expected a threshold >= tau = {tau}")
    vals = dict(values) if values is not None else {}
    for s in [*anchor, *peers.values()]:
        vals.setdefault(s.key, s.y)
    guilty = set(convicted)
    stats: dict[Hashable, float] = {}
    if math.isfinite(conviction):
        for k in sorted(peers, key=repr):
            stats[k] = _z(cache, anchor, [peers[k]], vals)
            if stats[k] > conviction:
                guilty.add(k)
    waiting = [k for k in sorted(peers, key=repr) if k not in guilty]
    accepted: list[Hashable] = []
    while waiting:  # growth from the anchor
        base = [*anchor, *(peers[k] for k in accepted)]
        z = {k: _z(cache, base, [peers[k]], vals) for k in waiting}
        stats.update(z)
        best = min(z, key=z.__getitem__)
        if z[best] > tau:
            break
        cache.extend(base, [peers[best]])  # the next base, grown by a block
        accepted.append(best)
        waiting.remove(best)
    rejected = sorted(waiting, key=lambda k: -stats[k])
    disputed: list[Hashable] = []
    for c in reversed(rejected):  # disputes, the closest call first
        for a in list(accepted):
            rest = [*anchor, *(peers[k] for k in accepted if k != a)]
            if (_z(cache, rest, [peers[c]], vals) <= tau
                    and _z(cache, [*rest, peers[c]], [peers[a]], vals) > tau):
                log.debug("screening: %r and %r contradict each other", a, c)
                accepted.remove(a)
                disputed.append(a)
    accepted.sort(key=repr)
    final = cache.gain([*anchor, *(peers[k] for k in accepted)])
    return Screening(
        accepted=tuple(accepted),
        removed=tuple(rejected),
        disputed=tuple(disputed),
        convicted=tuple(sorted(guilty, key=repr)),
        statistics=stats,
        worst=max((stats[k] for k in accepted), default=0.0),
        budget=max(0, int(F) - len(guilty)),
        mean=final.mean(cache.stack(final, vals)),
        variance=final.variance.copy(),
    )
