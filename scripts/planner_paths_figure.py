"""Figure of the paths of every planner on one seed (docs/planners/paths.png).

Top row: each planner at the metres "paper" drove on the seed (budget per area = paper's
metres / areas, as in ``scripts/compare_planners.py``); bottom row: the full budget (the time
to the meeting only). The paper world without attackers, F = 0, kinematic backend; the
background is the true field, obstacles black, one colour per robot, the planned paths of all
areas. Each title gives the team-map RMSE, the distinct cells sensed and the metres driven.

Usage::

    OPENBLAS_NUM_THREADS=1 python scripts/planner_paths_figure.py --seed 1
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from compare_planners import PLANNERS, Readings, base_scenario

from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import with_overrides

ROOT = Path(__file__).resolve().parents[1]


class PathsAndReadings(Readings):
    def __init__(self) -> None:
        super().__init__()
        self.paths: list[tuple[int, np.ndarray]] = []

    def on_plan(self, *, t, area, robot, path, q, gain) -> None:
        super().on_plan(t=t, area=area, robot=robot, path=path, q=q, gain=gain)
        self.paths.append((robot, np.asarray(path, dtype=float)))


def panel(ax, sc, seed: int, planner: str, budget: float, size) -> None:
    obs = PathsAndReadings()
    result = run_mission(with_overrides(sc, {"planning.planner": planner,
                                             "planning.budget": budget}),
                         seed=seed, observer=obs)
    ny, nx = sc.grid().shape
    extent = (0, size[0], 0, size[1])
    ax.imshow(obs.truth.reshape(ny, nx), origin="lower", extent=extent, cmap="viridis",
              alpha=0.55)
    ax.imshow(np.ma.masked_where(obs.free.reshape(ny, nx), np.ones((ny, nx))), origin="lower",
              extent=extent, cmap="Greys", vmin=0, vmax=1)
    for robot, path in obs.paths:
        ax.plot(path[:, 0], path[:, 1], "-", color=f"C{robot}", lw=1.1)
    rmse, cells = obs.team_rmse(sc.field.noise)
    metres = sum(r.path_length for r in result.robots)
    ax.set_title(f"{planner}: RMSE {rmse:.3f}\n{cells} cells, {metres:.0f} m", fontsize=9)
    ax.set_xlim(0, size[0])
    ax.set_ylim(0, size[1])
    ax.set_xticks([])
    ax.set_yticks([])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="paper_n4_f1")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "planners" / "paths.png")
    args = parser.parse_args()
    sc = base_scenario(args.config)
    paper = run_mission(with_overrides(sc, {"planning.planner": "paper"}), seed=args.seed)
    budget = sum(r.path_length for r in paper.robots) / sc.planning.areas
    size = tuple(sc.world.size)
    fig, axes = plt.subplots(2, len(PLANNERS), figsize=(3.2 * len(PLANNERS), 7.0))
    for j, planner in enumerate(PLANNERS):
        panel(axes[0, j], sc, args.seed, planner, 0.0 if planner == "paper" else budget, size)
        if planner == "paper":
            axes[1, j].axis("off")
            axes[1, j].text(0.5, 0.5, "paper: no budget\n(one MI cell per robot and area)",
                            ha="center", va="center", fontsize=9)
        else:
            panel(axes[1, j], sc, args.seed, planner, 0.0, size)
    axes[0, 0].set_ylabel(f"at paper's metres ({budget:.0f} m/area)")
    axes[1, 1].set_ylabel("full budget (time to the meeting)")
    fig.suptitle(f"{args.config}, seed {args.seed}, no attackers, F = 0, kinematic", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)


if __name__ == "__main__":
    main()
