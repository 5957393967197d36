"""``rmipp robustness``: probability that a meeting's communication graph is (r, s)-robust.

Reads a link-probability matrix (or draws a seeded random meeting), then prints ``P_r`` (paper
eq. 6) with its method and error, the expected number of communication rounds until the union of
realised graphs is robust (the paper's ``#_t``), the weakest links (largest ``dP_r / dp_uv``) and,
for one sampled realisation, whether it is robust and a violating pair if not.
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

import numpy as np

from rmipp.resilience.probability import (
    DiagramTooLarge,
    expected_rounds,
    link_sensitivity,
    probability_rs_robust,
    validate_probabilities,
)
from rmipp.resilience.robustness import is_rs_robust, violating_pair
from rmipp.sim.progress import Progress

__all__ = ["HELP", "NAME", "add_arguments", "load_matrix", "random_meeting", "run"]

NAME = "robustness"
HELP = "probability of (r,s)-robustness, expected rounds and weakest links of a meeting"

#: Links shorter than this are certain, longer than ``FAR`` impossible (metres).
NEAR, FAR = 3.0, 7.0


def load_matrix(path: str | Path) -> np.ndarray:
    """Load an (n, n) probability matrix from a ``.npy`` or ``.csv`` file."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".npy", ".csv"):
        raise ValueError(f"--matrix {path}: expected a .npy or .csv file, got {suffix or 'none'!r}")
    if not path.is_file():
        raise FileNotFoundError(f"--matrix {path}: no such file")
    try:
        if suffix == ".npy":
            matrix = np.load(path, allow_pickle=False)
        else:
            matrix = np.loadtxt(path, delimiter=",", ndmin=2)
    except (ValueError, OSError, EOFError) as exc:
        raise ValueError(f"--matrix {path}: cannot read a numeric matrix ({exc})") from exc
    try:
        return validate_probabilities(matrix)
    except ValueError as exc:
        raise ValueError(f"--matrix {path}: {exc}") from exc


def random_meeting(n: int, seed: int | None, side: float | None = None) -> np.ndarray:
    """A seeded random meeting: n robots uniform in a square, distance-decaying links.

    ``p = 1`` below :data:`NEAR` metres, ``0`` beyond :data:`FAR`, and a smooth decay
    ``(1 - t)^2 (1 + 2 t)`` with ``t = (d - NEAR) / (FAR - NEAR)`` in between; each direction
    is scaled by its own factor in [0.8, 1] (asymmetric radios), which keeps certain links
    certain. The square's side grows with sqrt(n) (9 m for 6 robots).
    """
    if n < 2:
        raise ValueError(f"--random needs at least 2 robots, got {n}")
    rng = np.random.default_rng(seed)
    side = 9.0 * math.sqrt(n / 6.0) if side is None else side
    pos = rng.uniform(0.0, side, size=(n, 2))
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    t = np.clip((d - NEAR) / (FAR - NEAR), 0.0, 1.0)
    p = (1.0 - t) ** 2 * (1.0 + 2.0 * t)
    scale = rng.uniform(0.8, 1.0, size=(n, n))
    p = np.where((p > 0.0) & (p < 1.0), p * scale, p)
    np.fill_diagonal(p, 0.0)
    return p


def add_arguments(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--matrix", metavar="FILE", help="link probabilities P[u, v] (.npy/.csv)")
    source.add_argument("--random", metavar="N", type=int, help="a seeded random N-robot meeting")
    parser.add_argument("--seed", type=int, default=0, help="seed (meeting, sampling)")
    parser.add_argument("--r", type=int, default=2, help="r of (r,s)-robustness (default 2)")
    parser.add_argument("--s", type=int, default=2, help="s of (r,s)-robustness (default 2)")
    parser.add_argument(
        "--method", choices=("auto", "exact", "monte_carlo"), default="auto", help="P_r method"
    )
    parser.add_argument("--samples", type=int, default=100_000, help="Monte Carlo samples")
    parser.add_argument("--max-rounds", type=int, default=1000, help="cap on rounds")
    parser.add_argument("--top", type=int, default=5, help="number of weakest links shown")
    parser.add_argument("--no-progress", action="store_true", help="no progress on standard error")


def run(args: argparse.Namespace) -> int:
    logging.getLogger("dd").setLevel(logging.WARNING)  # one "Using CUDD" line per diagram
    if args.top < 0:
        raise ValueError(f"--top must be >= 0, got {args.top}")
    mc_seed, rounds_seed, graph_seed, meeting_seed = np.random.SeedSequence(args.seed).spawn(4)
    if args.matrix is not None:
        P = load_matrix(args.matrix)
        source = f"matrix {args.matrix}"
    else:
        P = random_meeting(args.random, meeting_seed.generate_state(1)[0])
        source = f"random meeting of {args.random} robots (seed {args.seed})"
    n = len(P)
    r, s = args.r, args.s
    uncertain = int(np.count_nonzero((P > 0) & (P < 1)))
    print(f"{source}: n = {n}, {uncertain} uncertain links, (r, s) = ({r}, {s})")

    show = not getattr(args, "no_progress", False)
    with Progress(label="P_r samples", unit="graphs", enabled=show, every=5.0) as bar:
        prob = probability_rs_robust(
            P,
            r,
            s,
            method=args.method,
            samples=args.samples,
            seed=np.random.default_rng(mc_seed),
            progress=bar.report,
        )
    detail = (
        f"{prob.node_count} diagram nodes"
        if prob.method == "exact"
        else (f"+/- {prob.stderr:.2g} (1 s.e., {prob.samples} samples)")
    )
    print(f"P_r = {prob.value:.6f}  [{prob.method}, {detail}]")

    with Progress(label="rounds runs", enabled=show, every=5.0) as bar:
        rounds = expected_rounds(
            P,
            r,
            s,
            method=args.method,
            max_rounds=args.max_rounds,
            samples=min(args.samples, 20_000),
            seed=np.random.default_rng(rounds_seed),
            progress=bar.report,
        )
    if not rounds.possible:
        print("expected rounds = inf  [even the union of all possible links is not robust]")
    else:
        err = "" if rounds.method == "exact" else f" +/- {rounds.stderr:.2g}"
        cap = (
            f", truncated at {rounds.max_rounds} rounds (tail {rounds.tail:.2g})"
            if rounds.truncated
            else ""
        )
        print(f"expected rounds = {rounds.value:.4f}{err}  [{rounds.method}{cap}]")

    if args.top and prob.method == "exact":
        try:
            grad = link_sensitivity(P, r, s)
        except DiagramTooLarge:
            grad = None
        if grad is not None:
            order = np.argsort(-grad, axis=None, kind="stable")
            print("weakest links (largest dP_r/dp):")
            for flat in order[: args.top]:
                u, v = divmod(int(flat), n)
                if u == v or grad[u, v] <= 0.0:
                    break
                print(f"  {u} -> {v}: p = {P[u, v]:.3f}, dP_r/dp = {grad[u, v]:.4f}")
    elif args.top:
        print("weakest links: skipped (needs the exact method)")

    graph = np.random.default_rng(graph_seed).random((n, n)) < P
    robust = is_rs_robust(graph, r, s)
    print(f"sampled realisation: {int(graph.sum())} links, ({r}, {s})-robust: {robust}")
    if not robust:
        a, b = violating_pair(graph, r, s)
        print(f"  violating pair: S1 = {sorted(a)}, S2 = {sorted(b)}")
    return 0
