"""Figures of the experiments: the paper's Fig. 6, bar charts of Tables I and II, sweep plots,
and the paper's comparison NR - R on the physics and the kinematic backend side by side.

Fig. 6 of Wehbe & Williams compares, for one run with n = 4 and n_a = 1, the actual field, the
initial knowledge of the robots, and the maps learned by a well-behaving robot with resilient (R)
and non-resilient (NR) MIPP. :func:`fig6_data` re-runs one seed both ways with a
:class:`CollectingObserver`, which keeps the true field and the chosen robot's last map.

The mission reports the initial knowledge -- the posterior mean from the shared pilot
measurements under the prior hyperparameters, before any own reading (paper Section IV) -- as its
first ``on_maps`` call, then a map at the end of every area. :func:`initial_knowledge` computes the
same map independently from the mission's offline set-up (a cross-check, and a fallback).

All plotting uses matplotlib's Agg backend (files only, no display).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from rmipp.sim.experiments.backends import ConclusionRow
from rmipp.sim.experiments.tables import TABLE1_METRICS, Estimate, TableOneRow, TableTwoRow
from rmipp.sim.files import atomic_file
from rmipp.sim.mission.observer import NullObserver
from rmipp.sim.mission.scenario import Scenario, with_overrides

__all__ = [
    "CollectingObserver",
    "Fig6Data",
    "fig6_data",
    "initial_knowledge",
    "plot_backend_conclusions",
    "plot_fig6",
    "plot_sweep",
    "plot_table_one",
    "plot_table_two",
]

log = logging.getLogger(__name__)


class CollectingObserver(NullObserver):
    """Keeps what Fig. 6 needs: the true field, the grid and one robot's maps.

    Parameters
    ----------
    robot : int, optional
        Whose maps to keep; by default the first well-behaving robot (known at ``on_setup``).
    """

    def __init__(self, robot: int | None = None) -> None:
        self.robot = robot
        self.true_field: NDArray[np.float64] | None = None
        self.centres: NDArray[np.float64] | None = None
        self.grid_shape: tuple[int, int] | None = None
        self.blocked: NDArray[np.bool_] | None = None
        self.attacked: list[bool] = []
        self.first_map: NDArray[np.float64] | None = None
        self.last_map: NDArray[np.float64] | None = None
        self.last_variance: NDArray[np.float64] | None = None
        self.maps = 0

    def on_setup(self, **kwargs: Any) -> None:
        """Keep the true field, centres, grid shape, obstacle mask and roles."""
        self.true_field = np.array(kwargs["true_field"], dtype=float)
        self.centres = np.array(kwargs["centres"], dtype=float)
        self.grid_shape = tuple(int(v) for v in kwargs["grid_shape"])
        self.blocked = np.array(kwargs["blocked"], dtype=bool)
        self.attacked = [bool(a) for a in kwargs["attacked"]]
        if self.robot is None:
            normal = [i for i, a in enumerate(self.attacked) if not a]
            self.robot = normal[0] if normal else 0

    def on_maps(self, *, t: float, robot: int, mean: np.ndarray, variance: np.ndarray) -> None:
        """Keep the chosen robot's first and latest map."""
        if robot != self.robot:
            return
        if self.first_map is None:
            self.first_map = np.array(mean, dtype=float)
        self.last_map = np.array(mean, dtype=float)
        self.last_variance = np.array(variance, dtype=float)
        self.maps += 1


def initial_knowledge(scenario: Scenario, seed: int, robot: int = 0) -> NDArray[np.float64]:
    """The robots' initial map: the GP posterior mean (paper eq. 1) at every cell centre.

    Conditioned on the shared pilot measurements of ``seed`` under the prior hyperparameters
    (``[knowledge]``), i.e. what every robot knows before its first own reading. Uses the
    mission's offline set-up (:func:`rmipp.sim.mission.loop.prepare_mission`) so that the
    pilot cells and readings are exactly those of the run.
    """
    from rmipp.sim.mission.loop import prepare_mission

    offline, state = prepare_mission(scenario, int(seed))
    try:
        posterior = state.robots[robot].posterior()
        mean = posterior.predict(offline.world.grid.centres, return_var=False)
        return np.asarray(mean, dtype=float)
    finally:
        state.close()


@dataclass(frozen=True)
class Fig6Data:
    """The four panels of Fig. 6 (cell values, row-major over ``grid_shape``)."""

    scenario: str
    seed: int
    robot: int
    grid_shape: tuple[int, int]
    blocked: NDArray[np.bool_]
    true_field: NDArray[np.float64]
    initial: NDArray[np.float64]
    resilient: NDArray[np.float64]
    non_resilient: NDArray[np.float64]
    err_resilient: float
    err_non_resilient: float


def fig6_data(scenario: Scenario, seed: int = 0, robot: int | None = None) -> Fig6Data:
    """Run ``seed`` of ``scenario`` with R and NR in this process and collect Fig. 6's maps."""
    from rmipp.sim.mission.loop import run_mission

    sc = scenario
    if not sc.recording.maps_every_area:
        sc = with_overrides(sc, {"recording.maps_every_area": True})
    maps = {}
    errors = {}
    obs = None
    initial = None
    for rule in ("wmsr", "linear"):
        obs = CollectingObserver(robot)
        result = run_mission(sc, seed=seed, rule=rule, observer=obs)
        if obs.last_map is None:
            raise RuntimeError(f"the mission emitted no map for robot {obs.robot}")
        maps[rule] = obs.last_map
        errors[rule] = result.robots[obs.robot].err_field
        if initial is None and obs.maps > sc.planning.areas:  # initial map + one per area
            initial = obs.first_map
    if obs is None or obs.true_field is None or obs.grid_shape is None:
        raise RuntimeError("the mission reported no set-up data")
    return Fig6Data(
        scenario=scenario.name,
        seed=int(seed),
        robot=int(obs.robot or 0),
        grid_shape=obs.grid_shape,
        blocked=obs.blocked if obs.blocked is not None else np.zeros(0, bool),
        true_field=obs.true_field,
        initial=initial
        if initial is not None
        else initial_knowledge(sc, seed, int(obs.robot or 0)),
        resilient=maps["wmsr"],
        non_resilient=maps["linear"],
        err_resilient=float(errors["wmsr"]),
        err_non_resilient=float(errors["linear"]),
    )


def _save(fig: Any, path: str | Path) -> Path:
    target = Path(path)
    try:
        with atomic_file(target, "wb") as fh:
            fig.savefig(fh, format=target.suffix.lstrip(".") or "png", dpi=110,
                        bbox_inches="tight")
    finally:
        plt.close(fig)
    return target


def plot_fig6(data: Fig6Data, path: str | Path) -> Path:
    """Fig. 6: actual field, initial knowledge, learned map with R and with NR (one colour scale
    set by the actual field)."""
    ny, nx = data.grid_shape
    panels = [
        ("Actual environmental GP", data.true_field),
        ("Initial knowledge of the GP", data.initial),
        (f"Learned, resilient (R)\nerr(y) = {data.err_resilient:.3f}", data.resilient),
        (f"Learned, non-resilient (NR)\nerr(y) = {data.err_non_resilient:.3f}", data.non_resilient),
    ]
    lo, hi = float(np.min(data.true_field)), float(np.max(data.true_field))
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.2), constrained_layout=True)
    image = None
    for ax, (title, values) in zip(axes, panels, strict=True):
        grid = np.array(values, dtype=float).reshape(ny, nx)
        if data.blocked.size == grid.size:
            grid = np.where(data.blocked.reshape(ny, nx), np.nan, grid)
        image = ax.imshow(grid, origin="lower", vmin=lo, vmax=hi, cmap="viridis")
        ax.set_title(title, fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(image, ax=axes, shrink=0.85, label="field value")
    fig.suptitle(
        f"{data.scenario}, seed {data.seed}: well-behaving robot {data.robot} "
        "(cf. Wehbe & Williams, Fig. 6)"
    )
    return _save(fig, path)


def _errorbars(estimates: Sequence[Estimate]) -> NDArray[np.float64]:
    low = [e.mean - e.low if math.isfinite(e.low) else 0.0 for e in estimates]
    high = [e.high - e.mean if math.isfinite(e.high) else 0.0 for e in estimates]
    return np.array([low, high], dtype=float)


def _bars(
    ax: Any,
    labels: Sequence[str],
    series: Sequence[tuple[str, Sequence[Estimate], Sequence[float]]],
    title: str,
) -> None:
    x = np.arange(len(labels), dtype=float)
    width = 0.8 / len(series)
    for k, (name, estimates, paper) in enumerate(series):
        pos = x - 0.4 + width * (k + 0.5)
        means = [e.mean for e in estimates]
        ax.bar(pos, means, width, yerr=_errorbars(estimates), capsize=3, label=f"{name} (ours)")
        if any(math.isfinite(p) for p in paper):
            ax.plot(pos, paper, "k_", markersize=14, markeredgewidth=2)
    ax.plot([], [], "k_", markersize=10, markeredgewidth=2, label="paper")
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=20, fontsize=8)
    ax.set_title(title)
    ax.legend(fontsize=8)


def plot_table_one(rows: Sequence[TableOneRow], path: str | Path) -> Path:
    """Table I as bars: R and NR per configuration, 95 % CIs, the paper's values as ticks."""
    metrics = list(dict.fromkeys(r.metric for r in rows))
    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 4), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        sel = [r for r in rows if r.metric == metric]
        _bars(
            ax,
            [r.configuration for r in sel],
            [
                ("R", [r.resilient for r in sel], [r.paper_resilient for r in sel]),
                ("NR", [r.non_resilient for r in sel], [r.paper_non_resilient for r in sel]),
            ],
            sel[0].label,
        )
    fig.suptitle("Table I: well-behaving robots, resilient vs non-resilient")
    fig.tight_layout()
    return _save(fig, path)


def plot_table_two(rows: Sequence[TableTwoRow], path: str | Path) -> Path:
    """Table II as bars: sb* and sb^r per configuration, 95 % CIs, the paper's values as ticks."""
    metrics = list(dict.fromkeys(r.metric for r in rows))
    fig, axes = plt.subplots(1, len(metrics), figsize=(6 * len(metrics), 4), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        sel = [r for r in rows if r.metric == metric]
        _bars(
            ax,
            [r.configuration for r in sel],
            [
                ("sb*", [r.best for r in sel], [r.paper_best for r in sel]),
                ("sb^r", [r.random for r in sel], [r.paper_random for r in sel]),
            ],
            sel[0].label,
        )
    fig.suptitle("Table II: communication at the chosen vs a random subarea")
    fig.tight_layout()
    return _save(fig, path)


def plot_backend_conclusions(rows: Sequence[ConclusionRow], path: str | Path) -> Path:
    """The paired NR - R difference per configuration on each backend, 95 % t-intervals.

    One panel per metric (the paper's three); a bar pair per configuration, kinematic and
    physics over the same seeds (:func:`rmipp.sim.experiments.backends.conclusions`). Where
    both bars stay clear of the zero line the kinematic shortcut does not change the verdict.
    """
    metrics = list(dict.fromkeys(r.metric for r in rows))
    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 4), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        sel = [r for r in rows if r.metric == metric]
        x = np.arange(len(sel), dtype=float)
        for k, (name, estimates) in enumerate(
            (("kinematic", [r.kinematic for r in sel]), ("physics", [r.physics for r in sel]))
        ):
            ax.bar(x - 0.2 + 0.4 * k, [e.mean for e in estimates], 0.4,
                   yerr=_errorbars(estimates), capsize=3, label=name)
        ax.axhline(0.0, color="k", linewidth=0.8)
        ax.set_xticks(x)
        ax.set_xticklabels([f"{r.configuration}\n({r.physics.n} seeds)" for r in sel],
                           rotation=20, fontsize=8)
        ax.set_title(f"{TABLE1_METRICS.get(metric, metric)}: NR - R (paired)")
        ax.legend(fontsize=8)
    fig.suptitle("The paper's comparison on both motion backends, same seeds")
    fig.tight_layout()
    return _save(fig, path)


def plot_sweep(
    points: Sequence[Mapping[str, Any]],
    parameter: str,
    metrics: Mapping[str, str],
    path: str | Path,
    tick_labels: Sequence[str] | None = None,
) -> Path:
    """Metrics against a swept parameter, one line per rule, 95 % CI bands.

    ``points`` are dicts with the parameter's ``value``, a ``group`` label (the other swept
    parameters, or ``""``) and ``estimates``: ``{rule: {metric: Estimate}}``. For a non-numeric
    parameter, ``value`` is the position in ``tick_labels``.
    """
    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 4), squeeze=False)
    groups = list(dict.fromkeys(p["group"] for p in points))
    rules = sorted({rule for p in points for rule in p["estimates"]}, reverse=True)
    names = {"wmsr": "R (W-MSR)", "linear": "NR (linear)"}
    for ax, (metric, label) in zip(axes[0], metrics.items(), strict=True):
        for group in groups:
            for rule in rules:
                sel = [p for p in points if p["group"] == group and rule in p["estimates"]]
                if not sel:
                    continue
                xs = np.array([float(p["value"]) for p in sel])
                est = [p["estimates"][rule][metric] for p in sel]
                order = np.argsort(xs)
                xs = xs[order]
                mean = np.array([est[i].mean for i in order])
                low = np.array([est[i].low for i in order])
                high = np.array([est[i].high for i in order])
                name = names.get(rule, rule) + (f", {group}" if group else "")
                (line,) = ax.plot(xs, mean, "o-", label=name)
                ok = np.isfinite(low) & np.isfinite(high)
                if ok.any():
                    ax.fill_between(xs[ok], low[ok], high[ok], color=line.get_color(), alpha=0.2)
        if tick_labels is not None:
            ax.set_xticks(range(len(tick_labels)))
            ax.set_xticklabels(tick_labels)
        ax.set_xlabel(parameter)
        ax.set_title(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)
