"""The suite's attacks crafted for one mission: shapes scaled to what the screening admits.

:func:`craft` turns an attack of :mod:`.attacks` into the versions the attackers sign (and, for
``"equivocate"``, which peer each version goes to). Scaled attacks take the signed scale c of
:func:`~.adversary.subthreshold_scale` over every honest robot's view and then check it with the
real screening (:func:`~.team.screen_robot`): while some honest robot that holds an attacker's
readings does not pool them, c shrinks by a fifth (at most 12 times). Of several shapes the one
that moves the honest robots' proposals most (RMS over the cells, mean over the robots) is kept.
Equivocation scales its lie to the half of the honest robots that admit the largest one
(:func:`~.attacks.split_targets`) and sends it only to them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.fusion.adversary import subthreshold_scale
from rmipp.planning.fusion.attacks import (
    ATTACKS,
    exclusive_shape,
    frame_blocks,
    honest_variance,
    smooth_bias,
    split_targets,
)
from rmipp.planning.fusion.exchange import Version, content_digest
from rmipp.planning.fusion.gain import GainCache, Source
from rmipp.planning.fusion.team import Received, View, screen_robot, version_order, view_of

__all__ = ["Payload", "craft"]

#: Largest |c| tried (an offset nobody can check could otherwise be unbounded).
MAX_SCALE = 1e3
SHRINK, TRIES = 0.8, 12

Blocks = dict[tuple[int, int], tuple[NDArray[np.float64], NDArray[np.float64]]]


@dataclass
class Payload:
    """What the attackers sign and send under one attack.

    ``blocks``: per attacker block (originator, meeting), the (positions, values) of each version
    it signs (one, or two for equivocation); ``sends``: per attacker, per honest robot, the
    versions it sends that robot directly (None: the same versions to everyone); ``info``: the
    record of the attack (shape, scale, targets).
    """

    blocks: dict[tuple[int, int], list[tuple[NDArray, NDArray]]]
    sends: dict[int, dict[int, set[Version]]] | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def versions(self) -> dict[Version, tuple[NDArray, NDArray]]:
        """Every version by name (originator, meeting, content digest)."""
        out = {}
        for (a, k), vs in self.blocks.items():
            for x, y in vs:
                out[(a, k, content_digest(x, y))] = (x, y)
        return out


@dataclass(frozen=True)
class Setting:
    """What :func:`craft` needs of the mission (plain data).

    ``truthful``: every block as an honest robot would send it (the attackers' true readings,
    without injection), one version each; ``holdings``: the versions every robot holds when
    everybody sends those; ``cache``: the screening gains; ``rng``: the attack's own stream.
    """

    truthful: Received
    holdings: Sequence[set[Version]]
    attackers: Sequence[int]
    honest: Sequence[int]
    cache: GainCache
    F: int
    tau: float
    conviction: float
    rng: np.random.Generator


def _blocks(s: Setting, which: Callable[[int], bool]) -> Blocks:
    return {v[:2]: s.truthful.versions[v] for v in sorted(s.truthful.versions, key=version_order)
            if which(int(v[0]))}


def _honest_sources(s: Setting) -> list[Source]:
    bad = set(s.attackers)
    return [s.truthful.pilot] + [Source(b, *v) for b, v in _blocks(s, lambda j: j not in bad)
                                 .items()]


def _stack(view: View, a: int, per_block: Mapping[tuple[int, int], NDArray]) -> NDArray:
    vs = view.chosen.get(a, [])
    return np.concatenate([per_block[v[:2]] for v in vs]) if vs else np.zeros(0)


def _admits(s: Setting, views: Sequence[View], offsets: Mapping[tuple[int, int], NDArray],
            base: Blocks) -> tuple[bool, float]:
    """Whether every view pools every attacker it holds, and the proposals' mean RMS shift."""
    ok, shifts = True, []
    for view in views:
        held = [a for a in s.attackers if a in view.peers]
        lied = {a: _stack(view, a, {b: base[b][1] + offsets[b] for b in base}) for a in held}
        result = screen_robot(s.cache, view, s.F, s.tau, s.conviction, values=lied)
        truthful = screen_robot(s.cache, view, s.F, s.tau, s.conviction)
        ok &= all(a in result.accepted for a in held)
        shifts.append(float(np.sqrt(np.mean((result.mean - truthful.mean) ** 2))))
    return ok, float(np.mean(shifts)) if shifts else 0.0


def _scale(s: Setting, views: Sequence[View], shape: Mapping[tuple[int, int], NDArray],
           base: Blocks) -> tuple[float, float]:
    """The verified scale of ``shape`` over ``views`` and its shift (module docstring)."""
    directions = [(v.anchor, v.peers, {a: _stack(v, a, shape) for a in s.attackers
                                       if a in v.peers}) for v in views]
    c = float(np.clip(subthreshold_scale(s.cache, directions, s.attackers, s.tau),
                      -MAX_SCALE, MAX_SCALE))
    shift = 0.0
    for _ in range(TRIES):
        ok, shift = _admits(s, views, {b: c * shape[b] for b in shape}, base)
        if ok:
            return c, shift
        c *= SHRINK
    return 0.0, 0.0


def _shapes(attack: str, s: Setting, base: Blocks) -> dict[str, dict[tuple[int, int], NDArray]]:
    """The candidate offset shapes v of a scaled attack, per attacker block."""
    honest, hyper = _honest_sources(s), s.cache.hyper
    last = max((b[1] for b in s.truthful.versions), default=0)
    if attack in ("subthreshold", "sleeper", "equivocate"):
        out = {"unverifiable": {b: honest_variance(honest, x, hyper) for b, (x, _) in
                                base.items()},
               "constant": {b: np.ones(len(y)) for b, (_, y) in base.items()}}
        if attack == "sleeper":
            out = {k: {b: v * (b[1] == last) for b, v in shape.items()} for k, shape in
                   out.items()}
        return out
    if attack == "smooth":
        keys = sorted(base)
        xs = np.concatenate([base[b][0] for b in keys]) if keys else np.zeros((0, 2))
        bias = smooth_bias(xs, hyper, s.rng)
        cuts = np.cumsum([0, *(len(base[b][1]) for b in keys)])
        return {"smooth": {b: bias[cuts[i]:cuts[i + 1]] * honest_variance(honest, base[b][0],
                                                                           hyper)
                           for i, b in enumerate(keys)}}
    if attack == "exclusive":
        return {"exclusive": {b: exclusive_shape(honest, x, y, hyper) for b, (x, y) in
                              base.items()}}
    raise ValueError(f"attack={attack!r} is not a scaled attack")


def _equivocate(s: Setting, views: list[View], base: Blocks) -> Payload:
    """Truth to some honest robots, the lie scaled for the others (module docstring)."""
    shape = _shapes("equivocate", s, base)["unverifiable"]
    alone = {v.robot: abs(_scale(s, [v], shape, base)[0]) for v in views}
    targets = split_targets(alone)
    c, shift = _scale(s, [v for v in views if v.robot in targets], shape, base)
    blocks, sends = {}, {}
    for b, (x, y) in base.items():
        lie = y + c * shape[b]
        blocks[b] = [(x, y), (x, lie)] if c != 0 else [(x, y)]
        for robot in s.honest:
            chosen = lie if robot in targets else y
            sends.setdefault(b[0], {}).setdefault(robot, set()).add(
                (b[0], b[1], content_digest(x, chosen)))
    info = {"shape": "unverifiable", "scale": c, "shift_rms": shift, "targets": targets}
    return Payload(blocks, sends, info)


def craft(attack: str, s: Setting) -> Payload:
    """The attackers' blocks under ``attack`` (one of :data:`~.attacks.ATTACKS` but
    ``"readings"``, which is the mission's own injection)."""
    if attack not in ATTACKS or attack == "readings":
        raise ValueError(f"attack={attack!r}: expected one of {ATTACKS[1:]}")
    bad = set(s.attackers)
    base = _blocks(s, lambda j: j in bad)
    views = [view_of(i, s.holdings[i], s.truthful) for i in s.honest]
    if attack == "frame":
        targets = {a: s.honest[k % len(s.honest)] for k, a in enumerate(sorted(bad))}
        framed = frame_blocks(s.cache, s.truthful.pilot, _blocks(s, lambda j: j not in bad),
                              base, targets, s.truthful.plans, s.truthful.tolerance)
        fabricated = sum(len(y) for b, (_, y) in framed.items() if y is not base[b][1])
        info = {"targets": {str(a): h for a, h in targets.items()}, "fabricated": fabricated}
        return Payload({b: [v] for b, v in framed.items()}, None, info)
    if attack == "equivocate":
        return _equivocate(s, views, base)
    best: tuple[float, str, float, dict] = (-1.0, "", 0.0, {})
    for name, shape in _shapes(attack, s, base).items():
        c, shift = _scale(s, views, shape, base)
        if shift > best[0]:
            best = (shift, name, c, shape)
    shift, name, c, shape = best
    blocks = {b: [(x, y + c * shape[b])] for b, (x, y) in base.items()}
    return Payload(blocks, None, {"shape": name, "scale": c, "shift_rms": shift})
