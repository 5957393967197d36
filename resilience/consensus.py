"""Linear and resilient (W-MSR, sliding-window W-MSR) consensus with attacker behaviours.

Every robot ``i`` holds a state ``x_i`` in R^d (in the mission: the GP hyperparameters
``(s_k, l_k)``, so ``d = 2``). In each communication round robot ``i`` receives one message
from each in-neighbour ``j`` of the round's graph (``adjacency[j, i]`` True) and updates

* linear consensus (paper eq. 5, ``equ:linear_consen``):
  ``x_i(t+1) = w_ii x_i(t) + sum_j w_ij x_j(t)``;
* W-MSR (LeBlanc et al. 2013; paper Sec. II-C): per component, drop up to ``F`` received values
  strictly larger than ``x_i`` (the largest) and up to ``F`` strictly smaller (the smallest),
  keep everything else (values equal to ``x_i`` included) and average the rest with ``x_i``;
* sliding-window W-MSR (Saldana et al. 2017): the same trimming applied to the most recent
  value heard from every neighbour within the last ``T`` rounds.

Compromised robots follow the F-total model (at most ``F`` of them, anywhere in the team; the
normal robots do not know which). Their behaviour is an :class:`Attacker`.

References
----------
.. [1] H. J. LeBlanc, H. Zhang, X. Koutsoukos, S. Sundaram, "Resilient asymptotic consensus in
   robust networks", IEEE JSAC 31(4):766-781, 2013. doi:10.1109/JSAC.2013.130413
.. [2] D. Saldana, A. Prorok, S. Sundaram, M. F. M. Campos, V. Kumar, "Resilient consensus for
   time-varying networks of dynamic agents", American Control Conference (ACC), 2017.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.resilience.attackers import (
    Attacker,
    ByzantineAttacker,
    PaperAttacker,
    StubbornAttacker,
)
from rmipp.resilience.consensus_step import (
    _check_adjacency,
    _check_F,
    _check_values,
    _check_weights,
    _linear,
    _wmsr_average,
    _wmsr_kept,
    linear_step,
    wmsr_step,
)
from rmipp.resilience.robustness import MAX_NODES, is_rs_robust

__all__ = [
    "RULES",
    "Attacker",
    "ByzantineAttacker",
    "ConsensusResult",
    "Exchanges",
    "PaperAttacker",
    "StubbornAttacker",
    "linear_step",
    "run_consensus",
    "wmsr_step",
]

logger = logging.getLogger(__name__)

RULES = ("linear", "wmsr", "sw-msr")

GraphSource = ArrayLike | Callable[[int], ArrayLike] | Iterable[ArrayLike]


# ----------------------------------------------------------------------------- the run


@dataclass(frozen=True)
class Exchanges:
    """What every robot received and kept in each round of a consensus run. Arrays read-only.

    Recorded only on request (``run_consensus(..., exchanges=True)``) so that a viewer can show
    how W-MSR trimmed each value (LeBlanc et al. 2013, Sec. III); recording changes no number
    of the run.

    Attributes
    ----------
    received : ndarray, shape (rounds, n, n, d)
        ``received[t, j, i, k]`` is component ``k`` of the value robot ``i`` used from robot
        ``j`` in round ``t`` (what ``j`` sent that round; for ``"sw-msr"`` the latest value
        remembered from ``j`` within the window), NaN where ``i`` had none from ``j``, and on
        the diagonal (a robot's own value is ``history[t, i]`` of the run).
    kept : ndarray of bool, shape (rounds, n, n, d)
        True where ``i`` averaged that value in. A finite ``received`` that is not kept was
        trimmed by W-MSR; linear consensus keeps every value it receives. Among equal values on
        a trimmed side the lower-indexed sender counts as trimmed. A compromised robot's row is
        what the rule would have kept; its new state is its behaviour's.
    """

    received: NDArray[np.float64]
    kept: NDArray[np.bool_]

    @property
    def trimmed(self) -> NDArray[np.bool_]:
        """(rounds, n, n, d): True where a received value was trimmed."""
        return np.isfinite(self.received) & ~self.kept


@dataclass(frozen=True)
class ConsensusResult:
    """Outcome of :func:`run_consensus`. Arrays are read-only.

    Attributes
    ----------
    final : ndarray, shape (n, d)
        States after the last round (compromised robots included).
    history : ndarray, shape (rounds + 1, n, d)
        States before round 0 (``history[0]``, after the attackers' ``start``) and after
        every round.
    normal : ndarray of bool, shape (n,)
        True for robots not compromised.
    converged : bool
        The spread of the normal robots' values is at most ``tol`` in every component.
    rounds : int
        Number of rounds run.
    spread : ndarray, shape (rounds + 1, d)
        Max minus min over normal robots, per component, for every entry of ``history``.
    consensus_value : ndarray, shape (d,)
        Mean of the normal robots' final values (their agreement when ``converged``).
    robust : ndarray of bool, shape (rounds,) or None
        Whether round ``t``'s graph (for ``"sw-msr"``: the union of the graphs of rounds
        ``max(0, t - window + 1) .. t``) was (F+1, F+1)-robust; None when not checked.
    robust_condition_met : bool or None
        Every round's graph (for ``"sw-msr"``: every full window's union, or the union of all
        rounds if the run was shorter than a window) was (F+1, F+1)-robust: the sufficient
        condition of LeBlanc et al. 2013 (F-total) / Saldana et al. 2017 held for the whole run.
        True for a run of zero rounds; None when not checked.
    rule, F, window : str, int, int
        The settings of the run.
    exchanges : Exchanges or None
        Per round, the values every robot received and kept (``exchanges=True``), else None.
    """

    final: NDArray[np.float64]
    history: NDArray[np.float64]
    normal: NDArray[np.bool_]
    converged: bool
    rounds: int
    spread: NDArray[np.float64]
    consensus_value: NDArray[np.float64]
    robust: NDArray[np.bool_] | None
    robust_condition_met: bool | None
    rule: str
    F: int
    window: int
    exchanges: Exchanges | None = None


def _graph_stream(graphs: GraphSource) -> Callable[[int], ArrayLike | None]:
    """Turn the accepted graph sources into ``t -> adjacency`` (None once exhausted)."""
    if callable(graphs):
        return graphs
    if isinstance(graphs, np.ndarray | list | tuple):
        arr = np.asarray(graphs)
        if arr.ndim == 2:
            return lambda t: arr
        if arr.ndim == 3:
            return lambda t: arr[t] if t < arr.shape[0] else None
        raise ValueError(
            f"graphs must be one adjacency (n, n) or a stack (R, n, n), got shape {arr.shape}"
        )
    try:
        it: Iterator[ArrayLike] = iter(graphs)
    except TypeError:
        raise ValueError(
            "graphs must be an adjacency (n, n), a stack (R, n, n), a callable round -> "
            f"adjacency or an iterable of adjacencies, got {type(graphs).__name__}"
        ) from None
    return lambda t: next(it, None)


def _attacker_output(value: ArrayLike, shape: tuple[int, ...], robot: int, what: str) -> NDArray:
    arr = np.asarray(value, dtype=float)
    try:
        arr = np.broadcast_to(arr, shape)
    except ValueError:
        raise ValueError(
            f"attacker of robot {robot}: {what} has shape {arr.shape}, expected {shape}"
        ) from None
    if not np.isfinite(arr).all():
        raise ValueError(f"attacker of robot {robot}: {what} must be finite, got {arr}")
    return arr


def _robust_flags(graphs: list[NDArray[np.bool_]], F: int) -> NDArray[np.bool_]:
    """(F+1, F+1)-robustness of each graph, each distinct graph checked once."""
    if not graphs:
        return np.zeros(0, dtype=bool)
    stack = np.stack(graphs)
    packed = np.packbits(stack.reshape(len(graphs), -1), axis=1)
    _, first, inverse = np.unique(packed, axis=0, return_index=True, return_inverse=True)
    flags = np.asarray(is_rs_robust(stack[first], F + 1, F + 1), dtype=bool).reshape(-1)
    return flags[inverse.reshape(-1)]


def _readonly(arr: NDArray) -> NDArray:
    arr.setflags(write=False)
    return arr


def run_consensus(
    initial: ArrayLike,
    graphs: GraphSource,
    *,
    F: int,
    rule: str = "wmsr",
    window: int = 1,
    attackers: Mapping[int, Attacker] | None = None,
    max_rounds: int = 1000,
    tol: float = 1e-6,
    weights: ArrayLike | None = None,
    check_robustness: bool | None = None,
    seed: int | None = None,
    beyond_tolerance: bool = False,
    exchanges: bool = False,
) -> ConsensusResult:
    """Run consensus rounds until the normal robots agree within ``tol``.

    Parameters
    ----------
    initial : array_like, shape (n, d)
        Starting states (compromised robots' entries are passed to their ``start``).
    graphs : adjacency (n, n), stack (R, n, n), callable ``t -> adjacency`` or iterable
        The realised communication graph of every round ``t = 0, 1, ...``;
        ``graphs[j, i]`` True when ``i`` hears ``j``. A single adjacency is used every round;
        a stack or an iterable ends the run when exhausted.
    F : int
        Bound on compromised robots (F-total model, LeBlanc et al. 2013): at most ``F``
        attackers, and ``n >= 2F + 1`` (no graph on fewer robots is (F+1, F+1)-robust).
        Also the number of values W-MSR trims on each side.
    rule : {"wmsr", "linear", "sw-msr"}
        W-MSR (LeBlanc et al. 2013), linear consensus (paper eq. 5), or sliding-window
        W-MSR (Saldana et al. 2017).
    window : int
        Sliding-window length ``T`` (rounds) for ``"sw-msr"``; must be 1 for the other rules.
        ``"sw-msr"`` with ``window=1`` is W-MSR.
    attackers : mapping robot -> Attacker, optional
        Compromised robots and their behaviour; the others follow ``rule``.
    max_rounds : int
        Upper bound on rounds.
    tol : float
        Agreement tolerance on the normal robots' spread, per component (absolute).
    weights : array_like, shape (n, n), optional
        Row-stochastic weights for ``"linear"`` (see :func:`linear_step`); default equal.
    check_robustness : bool, optional
        Check (F+1, F+1)-robustness of every round's graph (or window union) with the exact
        checker of :mod:`resilience.robustness` (each distinct graph once; cost grows as 2^n).
        Default: check when ``n <= MAX_NODES`` of that module, skip otherwise.
    seed : int, optional
        Seeds the attackers' generators (one stream per robot via ``SeedSequence.spawn``).
    beyond_tolerance : bool
        Accept more than ``F`` attackers (W-MSR still trims ``F`` values each side, so its
        guarantee is void): for experiments that show where it ends. Default False.
    exchanges : bool
        Also return, per round, the values every robot received and which it kept
        (:class:`Exchanges`); the states computed are the same either way. Default False.

    Returns
    -------
    ConsensusResult

    Raises
    ------
    ValueError
        Non-finite or mis-shaped values or graphs, bad ``F`` / ``window`` / ``rule`` /
        ``tol`` / ``max_rounds``, more than ``F`` attackers (unless ``beyond_tolerance``),
        attackers outside the team.

    Notes
    -----
    Running on graphs that are not (F+1, F+1)-robust is allowed (that is where W-MSR may fail);
    ``robust`` and ``robust_condition_met`` report it. With ``"sw-msr"`` a robot keeps, for
    every neighbour heard within the last ``window`` rounds, the most recent value it received,
    and applies the W-MSR trimming to that set (Saldana et al. 2017).
    """
    x = _check_values(initial, "initial").copy()
    F, window, w_linear = _check_run(rule, F, x.shape[0], window, weights, max_rounds, tol)
    attackers = _check_attackers(attackers, x.shape[0], F, beyond_tolerance)
    run = _Rounds(x, attackers, seed, rule=rule, F=F, window=window, weights=w_linear,
                  exchanges=exchanges)
    run.until(_graph_stream(graphs), max_rounds, tol)
    if check_robustness is None:
        check_robustness = x.shape[0] <= MAX_NODES
    return run.result(tol, check_robustness)


def _check_run(rule: str, F: int, n: int, window: int, weights: ArrayLike | None,
               max_rounds: int, tol: float) -> tuple[int, int, NDArray[np.float64] | None]:
    """``(F, window, linear weights)`` of a run after checking its settings."""
    if rule not in RULES:
        raise ValueError(f"unknown rule {rule!r}; expected one of {', '.join(map(repr, RULES))}")
    F = _check_F(F, n)
    if isinstance(window, bool) or not isinstance(window, int | np.integer) or window < 1:
        raise ValueError(f"window must be an integer >= 1, got {window!r}")
    window = int(window)
    if rule != "sw-msr" and window != 1:
        raise ValueError(f"window={window} is only meaningful for rule 'sw-msr', got {rule!r}")
    if weights is not None and rule != "linear":
        raise ValueError(f"weights apply to rule 'linear' only, got rule {rule!r}")
    w_linear = None if weights is None else _check_weights(weights, n)
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, int | np.integer):
        raise ValueError(f"max_rounds must be a non-negative integer, got {max_rounds!r}")
    if max_rounds < 0:
        raise ValueError(f"max_rounds must be a non-negative integer, got {max_rounds!r}")
    if not np.isfinite(tol) or tol < 0:
        raise ValueError(f"tol must be finite and >= 0, got {tol!r}")
    return F, window, w_linear


def _check_attackers(attackers: Mapping[int, Attacker] | None, n: int, F: int,
                     beyond_tolerance: bool) -> dict[int, Attacker]:
    """The compromised robots and their behaviours, checked against the team and F."""
    attackers = dict(attackers or {})
    for robot, behaviour in attackers.items():
        if isinstance(robot, bool) or not isinstance(robot, int | np.integer):
            raise ValueError(f"attacker key must be a robot index, got {robot!r}")
        if not 0 <= robot < n:
            raise ValueError(f"attacker robot {robot} is outside the team 0..{n - 1}")
        if not isinstance(behaviour, Attacker):
            raise ValueError(
                f"attacker of robot {robot} must provide start/send/update, got "
                f"{type(behaviour).__name__}"
            )
    if len(attackers) > F and not beyond_tolerance:
        raise ValueError(
            f"{len(attackers)} attackers {sorted(attackers)} exceed F={F} "
            "(F-total model: at most F compromised robots)"
        )
    return attackers


class _Rounds:
    """The state of a consensus run, advanced one communication round at a time."""

    def __init__(self, x: NDArray[np.float64], attackers: dict[int, Attacker],
                 seed: int | None, *, rule: str, F: int, window: int,
                 weights: NDArray[np.float64] | None, exchanges: bool) -> None:
        n, d = x.shape
        self.normal = np.ones(n, dtype=bool)
        self.normal[list(attackers)] = False
        self.rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n)]
        for robot, behaviour in attackers.items():
            x[robot] = _attacker_output(behaviour.start(x[robot].copy()), (d,), robot,
                                        "start value")
        self.x, self.attackers = x, attackers
        self.rule, self.F, self.window, self.weights = rule, F, window, weights
        self.recording = exchanges
        self.history = [x.copy()]
        self.spreads = [self.spread_of(x)]
        self.realised: list[NDArray[np.bool_]] = []
        self.memory = np.zeros((n, n, d))  # sw-msr: memory[j, i] last value i heard from j
        self.last_heard = np.full((n, n), -window - 1)  # round of that value
        self.received: list[NDArray[np.float64]] = []  # exchanges=True: per round (j, i, k)
        self.kept: list[NDArray[np.bool_]] = []

    def spread_of(self, state: NDArray[np.float64]) -> NDArray[np.float64]:
        return state[self.normal].max(axis=0) - state[self.normal].min(axis=0)

    def until(self, next_graph: Callable[[int], ArrayLike | None], max_rounds: int,
              tol: float) -> None:
        """Rounds until the normal robots agree within ``tol``, ``max_rounds`` are run or the
        graphs run out."""
        t = 0
        while t < max_rounds and not (self.spreads[-1] <= tol).all():
            raw = next_graph(t)
            if raw is None:
                logger.debug("graph source exhausted after %d rounds", t)
                break
            self.round(t, _check_adjacency(raw, self.x.shape[0], f"graph of round {t}"))
            t += 1

    def round(self, t: int, adjacency: NDArray[np.bool_]) -> None:
        """Round ``t`` on its graph: the messages (the attackers' own), the rule's update and
        the attackers' states."""
        x, n, d = self.x, self.x.shape[0], self.x.shape[1]
        self.realised.append(adjacency)
        messages = np.repeat(x[:, None, :], n, axis=1)
        for robot, behaviour in self.attackers.items():
            receivers = np.flatnonzero(adjacency[robot])
            sent = behaviour.send(t, x[robot].copy(), receivers, self.rngs[robot])
            messages[robot, receivers] = _attacker_output(
                sent, (len(receivers), d), robot, f"message of round {t}"
            )
        if self.rule == "linear":
            proposed = _linear(x, adjacency, messages, self.weights)
            if self.recording:
                heard = np.broadcast_to(adjacency[:, :, None], messages.shape)
                self.received.append(np.where(heard, messages, np.nan))
                self.kept.append(heard.copy())
        else:
            self.memory[adjacency] = messages[adjacency]
            self.last_heard[adjacency] = t
            recent = self.last_heard > t - self.window
            recv, keep = _wmsr_kept(x, recent, self.memory, self.F)
            proposed = _wmsr_average(x, recv, keep)
            if self.recording:  # (receiver, component, sender) -> (sender, receiver, component)
                heard = np.broadcast_to(recent.T[:, None, :], recv.shape)
                self.received.append(np.transpose(np.where(heard, recv, np.nan), (2, 0, 1)))
                self.kept.append(np.transpose(keep, (2, 0, 1)))
        for robot, behaviour in self.attackers.items():
            proposed[robot] = _attacker_output(
                behaviour.update(t, x[robot].copy(), proposed[robot].copy()), (d,), robot,
                f"state after round {t}",
            )
        self.x = proposed
        self.history.append(proposed.copy())
        self.spreads.append(self.spread_of(proposed))


    def result(self, tol: float, check_robustness: bool) -> ConsensusResult:
        """The run as a :class:`ConsensusResult` (its graphs checked for robustness if
        asked)."""
        t = len(self.realised)
        converged = bool((self.spreads[-1] <= tol).all())
        robust, condition = (_robustness(self.realised, self.rule, self.window, self.F)
                             if check_robustness else (None, None))
        logger.debug("%s consensus: %d rounds, converged=%s, robust condition=%s", self.rule,
                     t, converged, condition)
        final = _readonly(self.x.copy())
        return ConsensusResult(
            final=final,
            history=_readonly(np.stack(self.history)),
            normal=_readonly(self.normal),
            converged=converged,
            rounds=t,
            spread=_readonly(np.stack(self.spreads)),
            consensus_value=_readonly(final[self.normal].mean(axis=0)),
            robust=robust,
            robust_condition_met=condition,
            rule=self.rule,
            F=self.F,
            window=self.window,
            exchanges=(_exchanges(self.received, self.kept, self.x.shape) if self.recording
                       else None),
        )


def _robustness(realised: list[NDArray[np.bool_]], rule: str, window: int,
                F: int) -> tuple[NDArray[np.bool_], bool]:
    """Whether every round's graph (for ``"sw-msr"``: every window's union) was (F+1, F+1)-
    robust, and whether the sufficient condition held for the whole run."""
    t = len(realised)
    if rule == "sw-msr" and window > 1:
        unions = [np.any(realised[max(0, s - window + 1) : s + 1], axis=0) for s in range(t)]
        robust = _robust_flags(unions, F)
        # full windows only; a run shorter than one window is judged on its whole union
        condition = bool(robust[window - 1 :].all()) if t >= window else bool(robust[-1:].all())
    else:
        robust = _robust_flags(realised, F)
        condition = bool(robust.all())
    return _readonly(robust), condition


def _exchanges(received: list[NDArray], kept: list[NDArray], shape: tuple[int, int]) -> Exchanges:
    """The per-round lists as read-only (rounds, n, n, d) stacks."""
    n, d = shape
    if not received:
        return Exchanges(_readonly(np.zeros((0, n, n, d))), _readonly(np.zeros((0, n, n, d), bool)))
    return Exchanges(_readonly(np.stack(received)), _readonly(np.stack(kept)))
