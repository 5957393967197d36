"""The ``rmipp`` command line.

Every sub-command lives in its own module under :mod:`sim.commands` and is listed in
:data:`COMMANDS`. Bad input anywhere below raises :class:`ValueError` (or a subclass); this module
turns it into one line on standard error and exit code 2. ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from rmipp.sim.commands.outputs import signals_as_interrupt
from rmipp.sim.threads import set_single_thread_environment

# One BLAS thread (see sim.threads); this must happen before numpy loads.
set_single_thread_environment()

__all__ = ["COMMANDS", "EXIT_USAGE", "build_parser", "main"]

#: Sub-command modules, in the order ``rmipp --help`` lists them.
COMMANDS: tuple[str, ...] = (
    "run", "validate", "scenarios", "view", "robustness", "montecarlo", "reproduce", "sweep",
)

#: Exit code for bad input (a malformed file, an out-of-range value), as argparse uses.
EXIT_USAGE = 2

log = logging.getLogger("rmipp")


def _command_modules():
    modules = []
    for name in COMMANDS:
        try:
            modules.append(importlib.import_module(f"rmipp.sim.commands.{name}"))
        except ModuleNotFoundError as exc:  # a command whose module is not there yet
            if exc.name != f"rmipp.sim.commands.{name}":
                raise
    return modules


def _add_common(parser: argparse.ArgumentParser, default: object) -> None:
    """``--debug`` and ``--verbose``: before the sub-command (``default`` False) or after it
    (``default`` SUPPRESS, so that an absent flag keeps the value given before)."""
    parser.add_argument(
        "--debug", action="store_true", default=default, help="show tracebacks and debug logs"
    )
    parser.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        default=default,
        help="log every step of the library code",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rmipp",
        description="Resilient multi-robot informative path planning.",
    )
    _add_common(parser, False)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in _command_modules():
        cmd = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        _add_common(cmd, argparse.SUPPRESS)  # also accepted after the sub-command
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.DEBUG if args.debug else logging.INFO if args.verbose else logging.WARNING
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if not args.debug:
        logging.getLogger("dd").setLevel(logging.WARNING)
    try:
        with signals_as_interrupt():  # SIGTERM and SIGHUP clean up as Ctrl-C does
            return int(args._run(args) or 0)
    except (ValueError, FileNotFoundError, IsADirectoryError) as exc:
        if args.debug:
            raise
        print(f"rmipp {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # a write fault: a full disk, a path under a file, no permission
        if args.debug:
            raise
        where = f": {exc.filename}" if exc.filename else ""
        print(f"rmipp {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"rmipp {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
