"""Single-line mutation testing of one module against its own tests (run on demand, not in CI).

Every mutant is one small change to the source of one function body, found on the AST:

* ``op``: an arithmetic, bitwise or augmented-assignment operator swapped
  (``+ <-> -``, ``* <-> /``, ``// -> /``, ``% -> *``, ``** -> *``, ``<< <-> >>``, ``& <-> |``,
  ``^ -> &``);
* ``cmp``: a comparison flipped (``< <-> <=``, ``> <-> >=``, ``== <-> !=``, ``is <-> is not``,
  ``in <-> not in``);
* ``bool``: ``and <-> or``; ``not``: ``not x -> x``, ``-x -> x``;
* ``const``: a number ``k -> k + 1`` (``True <-> False``);
* ``stmt``: a statement (an assignment, an expression, a ``raise``, ``continue`` or ``break``)
  replaced by ``pass``.

Docstrings, strings, f-strings, type annotations, ``log.*`` calls and module-level code are not
mutated. The replacement is spliced into the exact source span of the node (an expression is
parenthesised), so the mutant differs from the module in one place and the report shows the
line before and after.

Each mutant runs in a forked child of one parent that has imported the third-party libraries
once: the child drops every ``rmipp`` module, loads the mutated module under its own name, then
runs ``pytest -x`` on the module's test files. No file on disk is changed. A mutant is *killed*
when the tests fail, *timeout* when they run past ``timeout`` (counted as killed, as mutmut
does), *survived* when they pass. Before the mutants, the same tests run on the unmutated module
and must pass.

Which tests belong to a module: ``[tool.rmipp.mutation.tests]`` in ``pyproject.toml`` (module
path -> list of test files), else ``tests/<folder>/test_<stem>.py``. Usage (see
``docs/mutation.md``)::

    nice -n 15 python scripts/mutate.py resilience/robustness.py
    nice -n 15 python scripts/mutate.py planning/gp.py --sample 25 --seed 1 --json out.json
    python scripts/mutate.py resilience/robustness.py --list          # the mutants, no run
    python scripts/mutate.py resilience/robustness.py --show 17       # one mutant's diff
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import dataclasses
import difflib
import json
import os
import random
import signal
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Repository folder -> import package, read from pyproject's ``[tool.setuptools.package-dir]``.
PACKAGE_DIRS = {
    folder: package for package, folder in tomllib.loads(
        (ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]["package-dir"]
    .items()
}

_BINOP_SWAPS: dict[type, type] = {
    ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult,
    ast.FloorDiv: ast.Div, ast.Mod: ast.Mult, ast.Pow: ast.Mult, ast.LShift: ast.RShift,
    ast.RShift: ast.LShift, ast.BitAnd: ast.BitOr, ast.BitOr: ast.BitAnd, ast.BitXor: ast.BitAnd,
    ast.MatMult: ast.Mult,
}
_CMP_SWAPS: dict[type, type] = {
    ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt, ast.Eq: ast.NotEq,
    ast.NotEq: ast.Eq, ast.Is: ast.IsNot, ast.IsNot: ast.Is, ast.In: ast.NotIn,
    ast.NotIn: ast.In,
}
_REMOVABLE = (ast.Assign, ast.AugAssign, ast.AnnAssign, ast.Expr, ast.Raise, ast.Continue,
              ast.Break)


@dataclasses.dataclass(frozen=True)
class Mutant:
    """One mutation: replace ``source[start:end]`` by ``text``."""

    id: int
    kind: str
    line: int
    start: int
    end: int
    text: str

    def apply(self, source: str) -> str:
        return source[: self.start] + self.text + source[self.end :]


def module_name(path: Path) -> str:
    """Dotted import name of a repository file (``resilience/robustness.py`` ->
    ``rmipp.resilience.robustness``)."""
    rel = path.resolve().relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[0] not in PACKAGE_DIRS:
        raise ValueError(f"{path}: expected a module under one of {sorted(PACKAGE_DIRS)}")
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join([PACKAGE_DIRS[parts[0]], *parts[1:]])


def test_files(path: Path) -> list[str]:
    """The module's own test files (configuration, else the naming convention)."""
    rel = path.resolve().relative_to(ROOT).as_posix()
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    mapping = config.get("tool", {}).get("rmipp", {}).get("mutation", {}).get("tests", {})
    if rel in mapping:
        files = list(mapping[rel])
    else:
        folder = Path(rel).parent
        files = [str(Path("tests") / folder / f"test_{Path(rel).stem}.py")]
    missing = [f for f in files if not (ROOT / f).is_file()]
    if missing:
        raise ValueError(f"{rel}: test files {missing} do not exist; configure "
                         "[tool.rmipp.mutation.tests] in pyproject.toml")
    return files


def _offsets(source: str) -> list[int]:
    """Character offset of the start of every line (1-based line numbers index it)."""
    out = [0, 0]
    for line in source.splitlines(keepends=True):
        out.append(out[-1] + len(line))
    return out


def _skipped_spans(tree: ast.AST) -> set[int]:
    """ids of nodes never mutated: annotations, f-strings, docstrings, ``log.*`` calls."""
    skip: set[int] = set()

    def mark(node: ast.AST | None) -> None:
        if node is not None:
            skip.update(id(n) for n in ast.walk(node))

    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr):
            mark(node)
        if isinstance(node, ast.arg | ast.AnnAssign):
            mark(node.annotation)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            mark(node.returns)
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                mark(body[0])
        if (isinstance(node, ast.Expr) and isinstance(node.value, ast.Call)
                and isinstance(node.value.func, ast.Attribute)
                and isinstance(node.value.func.value, ast.Name)
                and node.value.func.value.id in ("log", "logger", "logging")):
            mark(node)
    return skip


def _function_nodes(tree: ast.Module) -> list[ast.AST]:
    """Every node inside a function body (methods included), each once."""
    seen: set[int] = set()
    out: list[ast.AST] = []
    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            for stmt in fn.body:
                for node in ast.walk(stmt):
                    if id(node) not in seen:
                        seen.add(id(node))
                        out.append(node)
    return out


def _expr_text(node: ast.expr) -> str:
    return f"({ast.unparse(node)})"


def find_mutants(source: str) -> list[Mutant]:
    """All mutants of a module's function bodies, in source order, each one compiling."""
    tree = ast.parse(source)
    skip = _skipped_spans(tree)
    lines = _offsets(source)

    def span(node: ast.AST) -> tuple[int, int]:
        return (lines[node.lineno] + node.col_offset, lines[node.end_lineno] + node.end_col_offset)

    raw: list[tuple[str, ast.AST, str]] = []
    for node in _function_nodes(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOP_SWAPS:
            new = ast.BinOp(node.left, _BINOP_SWAPS[type(node.op)](), node.right)
            raw.append(("op", node, _expr_text(new)))
        elif isinstance(node, ast.AugAssign) and type(node.op) in _BINOP_SWAPS:
            new = ast.AugAssign(node.target, _BINOP_SWAPS[type(node.op)](), node.value)
            raw.append(("op", node, ast.unparse(new)))
        elif isinstance(node, ast.Compare):
            for k, op in enumerate(node.ops):
                if type(op) in _CMP_SWAPS:
                    ops = list(node.ops)
                    ops[k] = _CMP_SWAPS[type(op)]()
                    raw.append(("cmp", node, _expr_text(ast.Compare(node.left, ops,
                                                                    node.comparators))))
        elif isinstance(node, ast.BoolOp):
            other = ast.Or() if isinstance(node.op, ast.And) else ast.And()
            raw.append(("bool", node, _expr_text(ast.BoolOp(other, node.values))))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not | ast.USub):
            raw.append(("not", node, _expr_text(node.operand)))
        elif isinstance(node, ast.Constant) and type(node.value) in (int, float, bool):
            value = (not node.value) if isinstance(node.value, bool) else node.value + 1
            raw.append(("const", node, f"({value!r})"))
        if isinstance(node, _REMOVABLE) and not (
            isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
        ):
            raw.append(("stmt", node, "pass"))
    mutants: list[Mutant] = []
    seen: set[tuple[int, int, str]] = set()
    for kind, node, text in sorted(raw, key=lambda m: (span(m[1]), m[0], m[2])):
        start, end = span(node)
        if (start, end, text) in seen or source[start:end] == text:
            continue
        seen.add((start, end, text))
        candidate = Mutant(len(mutants), kind, node.lineno, start, end, text)
        try:
            compile(candidate.apply(source), "<mutant>", "exec")
        except SyntaxError:
            continue
        mutants.append(candidate)
    return mutants


def diff_line(source: str, mutant: Mutant) -> tuple[str, str]:
    """The first changed line before and after the mutation, stripped."""
    before = source.splitlines()
    after = mutant.apply(source).splitlines()
    for a, b in zip(before[mutant.line - 1 :], after[mutant.line - 1 :], strict=False):
        if a != b:
            return a.strip(), b.strip()
    return before[mutant.line - 1].strip(), after[mutant.line - 1].strip()


# ------------------------------------------------------------------ running
def _preload() -> None:
    """Import the heavy third-party libraries once, in the parent (children inherit them)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    os.environ.setdefault("CI", "1")
    os.environ.setdefault("MPLBACKEND", "Agg")
    os.environ["PYTHONDONTWRITEBYTECODE"] = "1"
    sys.dont_write_bytecode = True
    import importlib

    for name in ("numpy", "scipy.linalg", "scipy.optimize", "scipy.stats", "networkx",
                 "hypothesis", "pytest", "filterpy.kalman", "dd.autoref"):
        with contextlib.suppress(ImportError):
            importlib.import_module(name)


def _child(name: str, path: Path, source: str | None, tests: list[str]) -> int:
    """In a forked child: load ``source`` as module ``name`` (None: the original), run tests."""
    import importlib
    import importlib.util

    import pytest

    try:  # no example database (its replays would couple the mutants), fixed examples
        from hypothesis import settings

        settings.register_profile("mutation", database=None, derandomize=True)
        settings.load_profile("mutation")
    except ImportError:
        pass
    for mod in [m for m in sys.modules if m == "rmipp" or m.startswith("rmipp.")]:
        del sys.modules[mod]
    if source is not None:
        parent, _, leaf = name.rpartition(".")
        package = importlib.import_module(parent)
        if name in sys.modules:  # the package imported it: load again, mutated
            del sys.modules[name]
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        module.__dict__["__mutant__"] = True
        sys.modules[name] = module
        setattr(package, leaf, module)
        exec(compile(source, str(path), "exec"), module.__dict__)
    os.chdir(ROOT)
    args = ["-x", "-q", "-p", "no:cacheprovider", "--no-header", "-o", "addopts=",
            "-m", "not slow", "--benchmark-disable", *tests]
    code = pytest.main(args)
    if source is not None and getattr(sys.modules.get(name), "__mutant__", False) is not True:
        return 99  # the mutant was not the module the tests used
    return int(code)


def run_one(name: str, path: Path, source: str | None, tests: list[str], timeout: float,
            quiet: bool = True) -> tuple[str, float]:
    """Fork, run the tests on ``source``; returns (outcome, seconds)."""
    start = time.perf_counter()
    pid = os.fork()
    if pid == 0:  # child
        code = 98
        try:
            if quiet:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, 1)
                os.dup2(devnull, 2)
            code = _child(name, path, source, tests)
        finally:
            os._exit(code)
    deadline = start + timeout
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.perf_counter() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return "timeout", time.perf_counter() - start
        time.sleep(0.05)
    seconds = time.perf_counter() - start
    code = os.waitstatus_to_exitcode(status)
    if code == 0:
        return "survived", seconds
    if code == 99:
        return "not-applied", seconds
    if code in (1, 2, 3) or code < 0:  # tests failed, collection error, internal error, crash
        return "killed", seconds
    return f"error({code})", seconds


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("module", type=Path, help="a module file, e.g. resilience/robustness.py")
    ap.add_argument("--tests", nargs="+", help="test files (default: the configured ones)")
    ap.add_argument("--sample", type=int, default=0, help="run N seeded random mutants (0: all)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the sample")
    ap.add_argument("--ids", type=int, nargs="+", help="run only these mutants (ids of --list)")
    ap.add_argument("--timeout", type=float, default=3.0,
                    help="a mutant times out after this multiple of the clean run (+ 10 s)")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--show", type=int, help="print the diff of one mutant and exit")
    ap.add_argument("--json", type=Path, help="write the outcomes here")
    args = ap.parse_args(argv)

    path = (ROOT / args.module).resolve() if not args.module.is_absolute() else args.module
    if not path.is_file():
        print(f"error: {args.module} is not a file", file=sys.stderr)
        return 2
    try:
        name = module_name(path)
        tests = args.tests or test_files(path)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    source = path.read_text()
    mutants = find_mutants(source)
    rel = path.relative_to(ROOT).as_posix()
    if args.show is not None:
        if not 0 <= args.show < len(mutants):
            print(f"error: --show {args.show}: expected 0 .. {len(mutants) - 1}", file=sys.stderr)
            return 2
        sys.stdout.writelines(difflib.unified_diff(
            source.splitlines(keepends=True), mutants[args.show].apply(source).splitlines(True),
            f"a/{rel}", f"b/{rel}"))
        return 0
    chosen = mutants
    if args.sample and args.sample < len(mutants):
        chosen = sorted(random.Random(args.seed).sample(mutants, args.sample), key=lambda m: m.id)
    if args.ids:
        unknown = sorted(set(args.ids) - {m.id for m in mutants})
        if unknown:
            print(f"error: --ids {unknown}: expected ids 0 .. {len(mutants) - 1}",
                  file=sys.stderr)
            return 2
        chosen = [m for m in mutants if m.id in set(args.ids)]
    if args.list:
        for m in chosen:
            before, after = diff_line(source, m)
            print(f"{m.id:4d} {m.kind:5s} {rel}:{m.line}: {before}  ->  {after}")
        return 0

    _preload()
    print(f"{rel} ({name}): {len(mutants)} mutants, running {len(chosen)}; tests {tests}",
          flush=True)
    outcome, clean = run_one(name, path, None, tests, timeout=3600.0, quiet=False)
    if outcome != "survived":
        print(f"error: the tests do not pass on the unmutated module ({outcome})",
              file=sys.stderr)
        return 1
    timeout = args.timeout * clean + 10.0
    print(f"clean run {clean:.1f} s; timeout {timeout:.0f} s", flush=True)
    results = []
    for m in chosen:
        outcome, seconds = run_one(name, path, m.apply(source), tests, timeout)
        before, after = diff_line(source, m)
        results.append({"id": m.id, "kind": m.kind, "line": m.line, "before": before,
                        "after": after, "outcome": outcome, "seconds": round(seconds, 2)})
        print(f"{m.id:4d} {outcome:9s} {seconds:6.1f}s {rel}:{m.line}: {before}  ->  {after}",
              flush=True)
    killed = sum(r["outcome"] in ("killed", "timeout") for r in results)
    survived = [r for r in results if r["outcome"] == "survived"]
    other = len(results) - killed - len(survived)
    score = killed / max(killed + len(survived), 1)
    print(f"{rel}: {killed} killed, {len(survived)} survived, {other} other; "
          f"score {score:.1%} of {killed + len(survived)}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(
            {"module": rel, "tests": tests, "mutants": len(mutants), "run": len(chosen),
             "seed": args.seed, "sample": args.sample, "clean_seconds": round(clean, 2),
             "killed": killed, "survived": len(survived), "other": other,
             "score": round(score, 4), "results": results}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
