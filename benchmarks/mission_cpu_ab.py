"""CPU per kinematic Monte Carlo mission, this checkout against an older commit, side by side.

Run: ``python benchmarks/mission_cpu_ab.py --against 0293f36 --seeds 20:24``.

Two long-lived worker processes, one importing this checkout and one a ``git archive`` of the
older commit (its folders mapped to ``rmipp.*`` the way ``pyproject.toml``'s ``package-dir``
does), each with one BLAS thread, its own empty cache directory and the offline products of the
five paper configurations built before the clock starts. For every (configuration, seed) both
run :func:`rmipp.sim.experiments.runner.execute_seed` with R then NR, in ABBA order (old first on
even steps, new first on odd ones), so that a change of machine load falls on both; the script
prints the process CPU seconds of each pair, the mean per mission and the ratio, and whether the
records of the two sides are identical. Figures taken beside other jobs are upper bounds; the
ratio is what to compare.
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
scenarios = Path(sys.argv[1])
names = sys.argv[2].split(",")
data = {n: scenario_to_dict(with_overrides(load_scenario(scenarios / f"{n}.toml"),
                                           {"motion.backend": "kinematic"})) for n in names}
for n in names:  # the offline products (comm map, meeting plan) before the clock starts
    execute_seed(run_task, [(data[n], 10**6, "wmsr"), (data[n], 10**6, "linear")])
print("ready", flush=True)
for line in sys.stdin:
    name, seed = line.split()
    start = time.process_time()
    out = execute_seed(run_task, [(data[name], int(seed), r) for r in ("wmsr", "linear")])
    cpu = time.process_time() - start
    print(json.dumps({"cpu": cpu, "lines": [json.dumps(l, sort_keys=True) for l, _ in out]}),
          flush=True)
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


def _start(python_path: str | None, cache: Path, scenarios: Path) -> subprocess.Popen[str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env |= {"OPENBLAS_NUM_THREADS": "1", "RMIPP_CACHE": str(cache)}
    if python_path:
        env["PYTHONPATH"] = python_path
    proc = subprocess.Popen([sys.executable, "-c", WORKER, str(scenarios), ",".join(CONFIGS)],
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
    args = parser.parse_args()
    first, last = (int(v) for v in args.seeds.split(":"))
    with tempfile.TemporaryDirectory(prefix="rmipp-ab-") as tmp:
        base = Path(tmp)
        old_root = _old_tree(args.against, base / "old")
        caches = {side: base / f"cache-{side}" for side in ("old", "new")}
        for path in caches.values():
            path.mkdir()
        workers = {
            "old": _start(str(old_root), caches["old"], base / "old" / "src" / "scenarios"),
            "new": _start(None, caches["new"], ROOT / "scenarios"),
        }
        cpu, same, steps = {"old": 0.0, "new": 0.0}, True, 0
        for step, (seed, name) in enumerate((s, n) for s in range(first, last) for n in CONFIGS):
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
        "records_identical": same,
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
