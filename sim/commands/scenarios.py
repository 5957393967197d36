"""``rmipp scenarios [show NAME]``: the shipped scenarios, listed or printed.

``rmipp scenarios`` lists every scenario that ships with the package, one per line with its
description; ``rmipp scenarios show NAME`` prints that scenario's TOML, to copy and edit. Every
command that takes a scenario file also takes one of these names.
"""

from __future__ import annotations

import argparse
import sys

from rmipp import scenarios as shipped

__all__ = ["HELP", "NAME", "add_arguments", "run"]

NAME = "scenarios"
HELP = "list the shipped scenarios, or print one (`rmipp scenarios show NAME`)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "action", nargs="?", choices=("list", "show"), default="list",
        help="list (default) or show one scenario's TOML",
    )
    parser.add_argument("name", nargs="?", help="with show: the scenario's name")


def run(args: argparse.Namespace) -> int:
    if args.action == "show":
        if not args.name:
            raise ValueError("`rmipp scenarios show` needs a scenario name; "
                             f"shipped: {', '.join(shipped.names())}")
        sys.stdout.write(shipped.path(args.name).read_text())
        return 0
    if args.name:
        raise ValueError(f"unexpected argument {args.name!r}; did you mean "
                         f"`rmipp scenarios show {args.name}`?")
    known = shipped.names()
    width = max(map(len, known), default=0)
    for name in known:
        print(f"{name:<{width}}  {shipped.description(name)}")
    return 0
