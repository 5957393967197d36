"""CPU per kinematic Monte Carlo mission, this checkout against an older commit, side by side.

Run: ``python benchmarks/mission_cpu_ab.py --against 0293f36 --seeds 20:24`` (``--backend
physics`` for the physics backend, ``--configs paper_n7_f2`` for fewer configurations).

Two long-lived worker processes, one importing this checkout and one a ``git archive`` of the
older commit (its folders mapped to ``rmipp.*`` the way ``pyproject.toml``'s ``package-dir``
does), each with one BLAS thread, its own empty cache directory and the offline products of the
five paper configurations built before the clock starts. For every (configuration, seed) both
run :func:`rmipp.sim.experiments.runner.execute_seed` with R then NR, in ABBA order (old first on
even steps, new first on odd ones), so that a change of machine load falls on both; the script
prints the process CPU seconds of each pair, the mean per mission and the ratio, whether the
records of the two sides are identical, and if not, the largest relative difference of a float
(the pinned records' test allows 1e-8) and every other value that differs. Figures taken
beside other jobs are upper bounds; the ratio is what to compare.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ("paper_n4_f1", "paper_n5_f1", "paper_n6_f1", "paper_n6_f2", "paper_n7_f2")

WORKER = r'''
import json, sys, time
from pathlib import Path
from rmipp.sim.experiments.runner import execute_seed, run_task
from rmipp.sim.mission.scenario import load_scenario, scenario_to_dict, with_overrides
from rmipp.sim.threads import limit_loaded_blas, set_single_thread_environment
set_single_thread_environment(force=True)
limit_loaded_blas()
try:  # the experiment workers' reuse of worlds, where the code has it
    from rmipp.sim.physics.world import reuse_worlds
    reuse_worlds()
except ImportError:
    pass
scenarios = Path(sys.argv[1])
names = sys.argv[2].split(",")
data = {n: scenario_to_dict(with_overrides(load_scenario(scenarios / f"{n}.toml"),
                                           {"motion.backend": sys.argv[3]})) for n in names}
for n in names:  # the offline products (comm map, meeting plan) before the clock starts
    execute_seed(run_task, [(data[n], 10**6, "wmsr"), (data[n], 10**6, "linear")])
print("ready", flush=True)
for line in sys.stdin:
    name, seed = line.split()
    start = time.process_time()
    out = execute_seed(run_task, [(data[name], int(seed), r) for r in ("wmsr", "linear")])
    cpu = time.process_time() - start
    print(json.dumps({"cpu": cpu, "lines": [l for l, _ in out]}), flush=True)
'''


def _old_tree(commit: str, where: Path) -> Path:
    """``commit``'s files under ``where/src`` and an import root ``where/pkg`` for them."""
    src, pkg = where / "src", where / "pkg" / "rmipp"
    src.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    # the commit's own package-dir mapping: "rmipp.<name>" = "<folder>"
    mapping = tomllib.loads((src / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-dir"]
    pkg.mkdir(parents=True)
    for package, folder in mapping.items():
        if package == "rmipp":
            for path in (src / folder).glob("*.py"):
                (pkg / path.name).write_bytes(path.read_bytes())
        else:
            (pkg / package.removeprefix("rmipp.")).symlink_to(src / folder)
    return pkg.parent


def differences(old: object, new: object, where: str = "") -> tuple[float, list[str]]:
    """The largest relative difference of two floats at the same place of two records, and
    every place where anything else differs (keys, lengths, types, counts, names)."""
    if isinstance(old, dict) and isinstance(new, dict):
        if set(old) != set(new):
            return 0.0, [f"{where or '.'}: keys {sorted(set(old) ^ set(new))}"]
        parts = [differences(old[k], new[k], f"{where}.{k}") for k in sorted(old)]
    elif isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        parts = [differences(a, b, f"{where}[{i}]") for i, (a, b) in
                 enumerate(zip(old, new, strict=True))]
    elif isinstance(old, float) and isinstance(new, float):
        scale = max(abs(old), abs(new), 1e-300)
        return (abs(old - new) / scale if old != new else 0.0), []
    else:
        same = old == new and type(old) is type(new)
        return 0.0, ([] if same else [f"{where}: {old!r} -> {new!r}"])
    return max([0.0, *(d for d, _ in parts)]), [m for _, ms in parts for m in ms]


def _start(python_path: str | None, cache: Path, scenarios: Path,
           backend: str, configs: tuple[str, ...]) -> subprocess.Popen[str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env |= {"OPENBLAS_NUM_THREADS": "1", "RMIPP_CACHE": str(cache)}
    if python_path:
        env["PYTHONPATH"] = python_path
    proc = subprocess.Popen([sys.executable, "-c", WORKER, str(scenarios), ",".join(configs),
                             backend],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True, cwd=cache, env=env)
    assert proc.stdout is not None
    if proc.stdout.readline().strip() != "ready":
        raise RuntimeError("a worker failed to start")
    return proc


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", default="main", help="the older commit (default: main)")
    parser.add_argument("--seeds", default="20:24", help="first:last seeds (default 20:24)")
    parser.add_argument("--backend", default="kinematic", choices=("kinematic", "physics"))
    parser.add_argument("--configs", default=",".join(CONFIGS),
                        help="comma-separated scenario names (default: the five paper ones)")
    args = parser.parse_args()
    first, last = (int(v) for v in args.seeds.split(":"))
    configs = tuple(args.configs.split(","))
    with tempfile.TemporaryDirectory(prefix="rmipp-ab-") as tmp:
        base = Path(tmp)
        old_root = _old_tree(args.against, base / "old")
        caches = {side: base / f"cache-{side}" for side in ("old", "new")}
        for path in caches.values():
            path.mkdir()
        workers = {
            "old": _start(str(old_root), caches["old"], base / "old" / "src" / "scenarios",
                          args.backend, configs),
            "new": _start(None, caches["new"], ROOT / "scenarios", args.backend, configs),
        }
        cpu, same, steps, worst, other = {"old": 0.0, "new": 0.0}, True, 0, 0.0, []
        for step, (seed, name) in enumerate((s, n) for s in range(first, last) for n in configs):
            got = {}
            for side in ("old", "new") if step % 2 == 0 else ("new", "old"):
                proc = workers[side]
                assert proc.stdin is not None
                assert proc.stdout is not None
                proc.stdin.write(f"{name} {seed}\n")
                proc.stdin.flush()
                got[side] = json.loads(proc.stdout.readline())
                cpu[side] += got[side]["cpu"]
            same &= got["old"]["lines"] == got["new"]["lines"]
            rel, msgs = differences(got["old"]["lines"], got["new"]["lines"])
            worst = max(worst, rel)
            other += [f"{name} seed {seed}{m}" for m in msgs]
            steps += 1
            print(f"{name} seed {seed}: old {got['old']['cpu']:.3f} s, "
                  f"new {got['new']['cpu']:.3f} s (two missions)", flush=True)
        for proc in workers.values():
            proc.stdin.close()  # type: ignore[union-attr]
            proc.wait()
    missions = 2 * steps
    print(json.dumps({
        "missions_per_side": missions,
        "old_cpu_per_mission": round(cpu["old"] / missions, 4),
        "new_cpu_per_mission": round(cpu["new"] / missions, 4),
        "old_over_new": round(cpu["old"] / cpu["new"], 3),
        "backend": args.backend,
        "records_identical": same,
        "largest_relative_difference": worst,
        "other_differences": other[:20],
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
