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


# ----------------------------------------------------------------------------- validation


def _check_values(values: ArrayLike, name: str = "values") -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 2:
        raise ValueError(
            f"{name} must be a 2-D array (n robots, d components), got shape {arr.shape}; "
            "reshape a scalar state with values[:, None]"
        )
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"{name} must have at least one robot and one component, got {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        i, k = np.argwhere(bad)[0]
        raise ValueError(f"{name} must be finite; found {arr[i, k]} at robot {i}, component {k}")
    return arr


def _check_adjacency(adjacency: ArrayLike, n: int, name: str = "adjacency") -> NDArray[np.bool_]:
    arr = np.asarray(adjacency)
    if arr.shape != (n, n):
        raise ValueError(f"{name} must have shape ({n}, {n}) to match the values, got {arr.shape}")
    if arr.dtype != np.bool_:
        if not np.issubdtype(arr.dtype, np.number):
            raise ValueError(f"{name} must be boolean or 0/1, got dtype {arr.dtype}")
        if not np.isin(arr, (0, 1)).all():
            raise ValueError(f"{name} must be boolean or 0/1 entries, got other values")
        arr = arr != 0
    out = arr.copy()
    np.fill_diagonal(out, False)  # the diagonal is ignored (convention)
    return out


def _check_messages(messages: ArrayLike | None, values: NDArray[np.float64]) -> NDArray:
    n, d = values.shape
    if messages is None:
        return np.broadcast_to(values[:, None, :], (n, n, d))
    arr = np.asarray(messages, dtype=float)
    if arr.shape != (n, n, d):
        raise ValueError(
            f"messages must have shape (n, n, d) = ({n}, {n}, {d}) with messages[j, i] the value "
            f"j sent to i, got {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise ValueError("messages must be finite")
    return arr


def _check_F(F: int, n: int | None = None) -> int:
    if isinstance(F, bool) or not isinstance(F, int | np.integer) or F < 0:
        raise ValueError(f"F must be a non-negative integer, got {F!r}")
    if n is not None and n < 2 * F + 1:
        raise ValueError(
            f"F={F} needs at least 2F+1={2 * F + 1} robots under the F-total model "
            f"(no graph on fewer is ({F + 1}, {F + 1})-robust), got n={n}"
        )
    return int(F)


# ----------------------------------------------------------------------------- one round


def linear_step(
    values: ArrayLike,
    adjacency: ArrayLike,
    *,
    messages: ArrayLike | None = None,
    weights: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """One round of linear consensus (paper eq. 5, ``equ:linear_consen``).

    ``x_i(t+1) = w_ii x_i(t) + sum_{j in N_i^in} w_ij m_ji`` with ``m_ji`` the value ``j``
    sent to ``i`` (its state unless ``messages`` says otherwise).

    Parameters
    ----------
    values : array_like, shape (n, d)
        Current states.
    adjacency : array_like of bool, shape (n, n)
        ``adjacency[j, i]`` True when ``i`` hears ``j`` this round; diagonal ignored.
    messages : array_like, shape (n, n, d), optional
        ``messages[j, i]`` is what ``j`` sent to ``i``; default: every robot sends its state.
    weights : array_like, shape (n, n), optional
        Row-stochastic ``weights[i, j]``: the weight receiver ``i`` gives sender ``j``
        (``weights[i, i]`` its own state). Weight on a sender not heard this round is moved to
        the robot's own state, so each row still sums to one. Default: equal weights,
        ``w_ij = 1 / (1 + |N_i^in|)``.

    Returns
    -------
    ndarray, shape (n, d)
    """
    x = _check_values(values)
    n = x.shape[0]
    heard = _check_adjacency(adjacency, n)
    m = _check_messages(messages, x)
    w_full = None if weights is None else _check_weights(weights, n)
    return _linear(x, heard, m, w_full)


def _check_weights(weights: ArrayLike, n: int) -> NDArray[np.float64]:
    w = np.asarray(weights, dtype=float)
    if w.shape != (n, n):
        raise ValueError(f"weights must have shape ({n}, {n}), got {w.shape}")
    if not np.isfinite(w).all() or (w < 0).any():
        raise ValueError("weights must be finite and non-negative")
    if not np.allclose(w.sum(axis=1), 1.0, rtol=0.0, atol=1e-9):
        raise ValueError(f"weights rows must sum to 1 (row-stochastic), got {w.sum(axis=1)}")
    return w


def _linear(x: NDArray, heard: NDArray, m: NDArray, weights: NDArray | None) -> NDArray:
    """Linear step on validated input (see :func:`linear_step`)."""
    if weights is None:
        w = heard.T.astype(float)  # w[i, j]: receiver i, sender j
        w /= (1.0 + w.sum(axis=1))[:, None]
    else:
        w = np.where(heard.T, weights, 0.0)
        np.fill_diagonal(w, 0.0)
    self_w = 1.0 - w.sum(axis=1)  # weight of senders not heard moves to the robot itself
    # new[i] = self_w[i] x[i] + sum_j w[i, j] m[j, i]
    return self_w[:, None] * x + np.einsum("ij,jid->id", w, m)


def wmsr_step(
    values: ArrayLike,
    adjacency: ArrayLike,
    F: int,
    *,
    messages: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """One round of W-MSR (LeBlanc et al. 2013; paper Sec. II-C), every component on its own.

    Robot ``i`` collects the values received from its in-neighbours. Among those strictly larger
    than its own value it removes the ``F`` largest (all of them if fewer than ``F``); among
    those strictly smaller it removes the ``F`` smallest (all if fewer); values equal to its own
    are kept. It then averages its own value with the ``k`` kept ones, each weight
    ``1 / (1 + k)``. The trimming is done independently per component.

    Parameters
    ----------
    values : array_like, shape (n, d)
        Current states (each robot's own value).
    adjacency : array_like of bool, shape (n, n)
        ``adjacency[j, i]`` True when ``i`` received a value from ``j``; diagonal ignored.
    F : int
        Number of values trimmed on each side.
    messages : array_like, shape (n, n, d), optional
        ``messages[j, i]`` is the value ``j`` sent to ``i`` (a Byzantine robot may send
        different values to different robots; the sliding window passes remembered values).
        Default: every robot sends its own state.

    Returns
    -------
    ndarray, shape (n, d)

    Notes
    -----
    Vectorised over receivers and components: one sort per (receiver, component) row of
    ``n`` received values, O(n^2 d log n) per round.
    """
    x = _check_values(values)
    F = _check_F(F)
    heard = _check_adjacency(adjacency, x.shape[0])
    m = _check_messages(messages, x)
    return _wmsr(x, heard, m, F)


def _rank(keys: NDArray) -> NDArray[np.intp]:
    """Position of every entry in its row when the last axis is sorted ascending."""
    return np.argsort(np.argsort(keys, axis=-1, kind="stable"), axis=-1, kind="stable")


def _wmsr(x: NDArray, heard: NDArray, m: NDArray, F: int) -> NDArray:
    """W-MSR step on validated input (see :func:`wmsr_step`)."""
    return _wmsr_average(x, *_wmsr_kept(x, heard, m, F))


def _wmsr_average(x: NDArray, recv: NDArray, kept: NDArray) -> NDArray:
    """Each robot's own value averaged with the values it kept, equal weights ``1 / (1 + k)``.

    Only the kept values are summed, so huge trimmed values cannot swamp them.
    """
    total = x + np.where(kept, recv, 0.0).sum(axis=-1)
    return total / (1.0 + kept.sum(axis=-1))


def _wmsr_kept(x: NDArray, heard: NDArray, m: NDArray, F: int) -> tuple[NDArray, NDArray]:
    """The values every robot received and which of them W-MSR keeps (LeBlanc et al. 2013).

    Returns ``recv`` and ``kept``, both (receiver i, component k, sender j): ``recv`` is what
    ``j`` sent ``i``, ``kept`` True where ``i`` heard ``j`` and did not trim that value. Among
    equal values on a trimmed side the lower-indexed sender is trimmed first (any choice leaves
    the same multiset, hence the same average).
    """
    n, d = x.shape
    recv = np.moveaxis(m, 0, -1)  # (receiver i, component k, sender j)
    h = np.broadcast_to(heard.T[:, None, :], (n, d, n))
    own = x[:, :, None]
    greater = h & (recv > own)
    less = h & (recv < own)
    # rank among the strictly larger values, largest first, and among the strictly smaller,
    # smallest first; ties in any order (dropping either of two equal values leaves the same
    # multiset).
    rank_hi = _rank(-np.where(greater, recv, -np.inf))
    rank_lo = _rank(np.where(less, recv, np.inf))
    removed = (greater & (rank_hi < F)) | (less & (rank_lo < F))
    return recv, h & ~removed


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
    n, d = x.shape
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
    normal = np.ones(n, dtype=bool)
    normal[list(attackers)] = False
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n)]
    for robot, behaviour in attackers.items():
        x[robot] = _attacker_output(behaviour.start(x[robot].copy()), (d,), robot, "start value")

    def spread_of(state: NDArray) -> NDArray:
        return state[normal].max(axis=0) - state[normal].min(axis=0)

    next_graph = _graph_stream(graphs)
    history = [x.copy()]
    spreads = [spread_of(x)]
    realised: list[NDArray[np.bool_]] = []
    memory = np.zeros((n, n, d))  # sw-msr: memory[j, i] last value i heard from j
    last_heard = np.full((n, n), -window - 1)  # round of that value
    received: list[NDArray[np.float64]] = []  # exchanges=True: per round (j, i, k)
    kept: list[NDArray[np.bool_]] = []
    t = 0
    while t < max_rounds and not (spreads[-1] <= tol).all():
        raw = next_graph(t)
        if raw is None:
            logger.debug("graph source exhausted after %d rounds", t)
            break
        adjacency = _check_adjacency(raw, n, f"graph of round {t}")
        realised.append(adjacency)

        messages = np.repeat(x[:, None, :], n, axis=1)
        for robot, behaviour in attackers.items():
            receivers = np.flatnonzero(adjacency[robot])
            sent = behaviour.send(t, x[robot].copy(), receivers, rngs[robot])
            messages[robot, receivers] = _attacker_output(
                sent, (len(receivers), d), robot, f"message of round {t}"
            )

        if rule == "linear":
            proposed = _linear(x, adjacency, messages, w_linear)
            if exchanges:
                heard = np.broadcast_to(adjacency[:, :, None], messages.shape)
                received.append(np.where(heard, messages, np.nan))
                kept.append(heard.copy())
        else:
            memory[adjacency] = messages[adjacency]
            last_heard[adjacency] = t
            recv, keep = _wmsr_kept(x, last_heard > t - window, memory, F)
            proposed = _wmsr_average(x, recv, keep)
            if exchanges:  # (receiver, component, sender) -> (sender, receiver, component)
                heard = np.broadcast_to((last_heard > t - window).T[:, None, :], recv.shape)
                received.append(np.transpose(np.where(heard, recv, np.nan), (2, 0, 1)))
                kept.append(np.transpose(keep, (2, 0, 1)))

        for robot, behaviour in attackers.items():
            proposed[robot] = _attacker_output(
                behaviour.update(t, x[robot].copy(), proposed[robot].copy()), (d,), robot,
                f"state after round {t}",
            )
        x = proposed
        history.append(x.copy())
        spreads.append(spread_of(x))
        t += 1

    converged = bool((spreads[-1] <= tol).all())
    robust: NDArray[np.bool_] | None = None
    condition: bool | None = None
    if check_robustness is None:
        check_robustness = n <= MAX_NODES
    if check_robustness:
        if rule == "sw-msr" and window > 1:
            unions = [np.any(realised[max(0, s - window + 1) : s + 1], axis=0) for s in range(t)]
            robust = _robust_flags(unions, F)
            # full windows only; a run shorter than one window is judged on its whole union
            condition = bool(robust[window - 1 :].all()) if t >= window else bool(robust[-1:].all())
        else:
            robust = _robust_flags(realised, F)
            condition = bool(robust.all())
        robust = _readonly(robust)
    logger.debug(
        "%s consensus: %d rounds, converged=%s, robust condition=%s", rule, t, converged, condition
    )
    final = _readonly(x.copy())
    return ConsensusResult(
        final=final,
        history=_readonly(np.stack(history)),
        normal=_readonly(normal),
        converged=converged,
        rounds=t,
        spread=_readonly(np.stack(spreads)),
        consensus_value=_readonly(final[normal].mean(axis=0)),
        robust=robust,
        robust_condition_met=condition,
        rule=rule,
        F=F,
        window=window,
        exchanges=_exchanges(received, kept, (n, d)) if exchanges else None,
    )


def _exchanges(received: list[NDArray], kept: list[NDArray], shape: tuple[int, int]) -> Exchanges:
    """The per-round lists as read-only (rounds, n, n, d) stacks."""
    n, d = shape
    if not received:
        return Exchanges(_readonly(np.zeros((0, n, n, d))), _readonly(np.zeros((0, n, n, d), bool)))
    return Exchanges(_readonly(np.stack(received)), _readonly(np.stack(kept)))
