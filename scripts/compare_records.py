"""Compare two mission records on their common keys: ``python scripts/compare_records.py OLD NEW``.

Prints the keys only one side has and every common leaf whose value differs; exit code 1 when a
common value differs (a record that only gained fields passes).
"""

from __future__ import annotations

import json
import sys
from typing import Any


def _walk(a: Any, b: Any, path: str, diffs: list[str], added: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            where = f"{path}.{key}" if path else key
            if key not in a:
                added.append(f"+ {where}")
            elif key not in b:
                added.append(f"- {where}")
            else:
                _walk(a[key], b[key], where, diffs, added)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _walk(x, y, f"{path}[{i}]", diffs, added)
    elif a != b:
        diffs.append(f"{path}: {a!r} -> {b!r}")


def main(old: str, new: str) -> int:
    diffs: list[str] = []
    added: list[str] = []
    with open(old) as fa, open(new) as fb:
        _walk(json.load(fa), json.load(fb), "", diffs, added)
    keys = sorted({a.split("[")[0] if "[" in a else a for a in added})
    print(f"{len(added)} keys on one side only ({len(keys)} distinct paths); "
          f"{len(diffs)} common values differ")
    for line in keys[:40]:
        print(" ", line)
    for line in diffs[:40]:
        print("  DIFF", line)
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
