"""The oracle hyperparameters: a maximum-likelihood fit to the whole noisy field.

The paper scores err(s_k) and err(l_k) against the hyperparameters the field was drawn from. One
25 x 25 m draw of a Gaussian process does not determine them: even a robot that measured every
location would not recover them exactly (the likelihood of one finite realisation is flat in
l_k and s_k jointly; Rasmussen & Williams 2006, section 5.4). The oracle separates the algorithm's
error from that floor: it fits the SE kernel by maximum likelihood (R&W section 5.4.1,
:func:`rmipp.planning.gp.fit_hyperparameters`) to one noisy reading at every free cell,
``y = f(x) + e``, ``e ~ N(0, noise^2)`` with the scenario's sensor noise. ``err_signal_oracle``
and ``err_length_oracle`` compare a robot's estimate with these values.

The readings come from their own random stream (:data:`ORACLE_SPAWN_KEY`, outside the mission's
named streams), so that computing the oracle never changes any other number of the run; the
result depends only on the world, the field table and the seed, and the resilient and
non-resilient runs of one seed share it (memoised in this process). It is also kept on disk
(unless ``[survey] cache = false``), keyed by a SHA-256 of exactly what it is computed from (the
cells, the latent field there, the noise, the true hyperparameters, the seed, the settings below
and the fitting code), so that the five paper configurations, which share the world and the
field, fit each seed's field once between them, in whichever worker gets there first.

The fit is cubic in the number of cells (a Cholesky factor per likelihood evaluation, N^2
memory): above :data:`ORACLE_MAX_CELLS` free cells it uses that many cells drawn uniformly
without replacement (from a stream of their own), a maximum-likelihood estimate from a random
design (R&W section 5.4.1) whose cost no longer grows with the world; worlds up to that size
(every shipped scenario) fit every cell as before, bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.gp import Hyperparameters, fit_hyperparameters
from rmipp.sim.files import atomic_file
from rmipp.sim.mission.cache import cache_directory, offline, world_key
from rmipp.sim.mission.plan_cache import code_fingerprint
from rmipp.sim.mission.scenario import Scenario

__all__ = [
    "ORACLE_MAX_CELLS",
    "ORACLE_RESTARTS",
    "ORACLE_SPAWN_KEY",
    "OracleFit",
    "fit_full_field",
    "oracle_fit",
    "oracle_key",
]

logger = logging.getLogger(__name__)

#: Bump to invalidate every stored oracle fit (a change of what the key covers).
ORACLE_KEY_VERSION = 1

#: Spawn key of the oracle's random stream (a child of ``SeedSequence(seed)`` that the
#: mission's named streams never reach: they use the keys 0 .. len(STREAMS) - 1).
ORACLE_SPAWN_KEY = 1000
#: Random restarts of the oracle fit besides its warm start at the true hyperparameters.
ORACLE_RESTARTS = 2
#: Most free cells the oracle fits (a random subset of bigger worlds; 1.6 times the paper's
#: 625 locations).
ORACLE_MAX_CELLS = 1024


@dataclass(frozen=True)
class OracleFit:
    """The full-field fit: its hyperparameters and whether the optimiser converged."""

    signal: float
    length: float
    converged: bool


def fit_full_field(
    cells: NDArray[np.float64],
    truth: NDArray[np.float64],
    noise: float,
    true_hyper: Hyperparameters,
    rng: np.random.Generator,
    restarts: int = ORACLE_RESTARTS,
) -> OracleFit:
    """Maximum-likelihood (s_k, l_k) of one noisy reading at every cell in ``cells``.

    Parameters
    ----------
    cells : (k, 2) locations (all free cells).
    truth : (k,) the latent field there.
    noise : sensor noise standard deviation (kept fixed in the fit, as the robots keep it).
    true_hyper : the warm start (the hyperparameters the field was drawn from).
    rng : source of the sensor noise and of the restarts.
    restarts : random restarts besides the warm start.
    """
    cells = np.asarray(cells, dtype=float)
    truth = np.asarray(truth, dtype=float)
    if cells.ndim != 2 or cells.shape[0] != truth.shape[0]:
        raise ValueError(
            f"cells must be (k, 2) and truth (k,), got {cells.shape} and {truth.shape}"
        )
    y = truth + rng.normal(0.0, noise, size=truth.shape) if noise > 0 else truth.copy()
    initial = Hyperparameters(true_hyper.signal, true_hyper.length, max(noise, 1e-4))
    fit = fit_hyperparameters(cells, y, initial=initial, restarts=restarts, seed=rng)
    return OracleFit(float(fit.hyper.signal), float(fit.hyper.length), bool(fit.converged))


def oracle_fit(
    scenario: Scenario,
    seed: int,
    cells: NDArray[np.float64],
    truth: NDArray[np.float64],
    true_signal: float,
    true_length: float,
) -> OracleFit:
    """:func:`fit_full_field` for one run, memoised by world, field table and seed."""
    noise = float(scenario.field.noise)

    def build() -> OracleFit:
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(ORACLE_SPAWN_KEY,)))
        true_hyper = Hyperparameters(true_signal, true_length, max(noise, 1e-4))
        use_cells, use_truth = cells, truth
        if len(cells) > ORACLE_MAX_CELLS:
            pick_rng = np.random.default_rng(
                np.random.SeedSequence(seed, spawn_key=(ORACLE_SPAWN_KEY, 1))
            )
            keep = np.sort(pick_rng.choice(len(cells), size=ORACLE_MAX_CELLS, replace=False))
            use_cells, use_truth = cells[keep], truth[keep]
        return fit_full_field(use_cells, use_truth, noise, true_hyper, rng)

    def build_or_load() -> OracleFit:
        if not scenario.survey.cache:
            return build()
        key = oracle_key(cells, truth, noise, true_signal, true_length, seed)
        return _cached(cache_directory() / f"oracle-{key[:32]}.json", key, build)

    return offline("oracle", world_key(scenario, "world", "field", extra=(seed,)), build_or_load)


def oracle_key(
    cells: NDArray[np.float64],
    truth: NDArray[np.float64],
    noise: float,
    true_signal: float,
    true_length: float,
    seed: int,
) -> str:
    """SHA-256 of everything the oracle fit is computed from, the fitting code included."""
    h = hashlib.sha256()
    settings = [ORACLE_KEY_VERSION, ORACLE_SPAWN_KEY, ORACLE_RESTARTS, ORACLE_MAX_CELLS,
                float(noise), float(true_signal), float(true_length), int(seed)]
    h.update(json.dumps(settings).encode())
    h.update(code_fingerprint(("rmipp.planning.gp", "rmipp.planning.likelihood",
                               "rmipp.sim.mission.oracle")).encode())
    for arr in (cells, truth):
        a = np.ascontiguousarray(arr, dtype="<f8")
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _cached(path: Path, key: str, build: Callable[[], OracleFit]) -> OracleFit:
    """The fit stored in ``path`` under ``key``, else ``build()`` (then stored atomically)."""
    try:
        data = json.loads(path.read_text())
        if data.get("key") == key:
            return OracleFit(float(data["signal"]), float(data["length"]),
                             bool(data["converged"]))
        logger.warning("oracle cache %s holds another key: refitting", path)
    except FileNotFoundError:
        pass
    except (OSError, ValueError, KeyError, TypeError) as exc:
        logger.warning("unreadable oracle cache %s (%s): refitting", path, exc)
    fit = build()
    try:
        with atomic_file(path) as fh:
            json.dump({"key": key, **asdict(fit)}, fh)
    except OSError as exc:
        logger.warning("could not cache the oracle fit in %s: %s", path, exc)
    return fit
