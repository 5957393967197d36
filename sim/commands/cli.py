"""The ``rmipp`` command line.

Every sub-command lives in its own module under :mod:`sim.commands` and is listed in
:data:`COMMANDS`. Bad input anywhere below raises :class:`ValueError` (or a subclass); this module
turns it into one line on standard error and exit code 2. ``--debug`` shows the traceback.

Start-up is kept short: ``rmipp --help`` loads no command module (the one-line helps are listed
here), and ``rmipp COMMAND ...`` loads only that command's module, whose heavy libraries
(pybullet, rerun, scipy.optimize, matplotlib) load only inside the functions that use them.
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

#: Sub-command modules, in the order ``rmipp --help`` lists them, with the one-line help that
#: each module's ``HELP`` repeats (a test keeps the two equal): listing loads no module.
COMMANDS: dict[str, str] = {
    "run": "run a scenario headless: rerun recording, result JSON, per-robot summary",
    "validate": "check scenario files and print every problem found in each",
    "scenarios": "list the shipped scenarios, or print one (`rmipp scenarios show NAME`)",
    "view": "open a .rrd recording in the rerun viewer (or print how to on a headless machine)",
    "robustness": "probability of (r,s)-robustness, expected rounds and weakest links of a "
    "meeting",
    "montecarlo": "run N seeded missions (resilient and non-resilient, paired) into a results "
    "directory",
    "reproduce": "regenerate the paper's Tables I and II and Fig. 6 (five configurations, R vs "
    "NR)",
    "sweep": "sweep scenario keys over values; a paired R/NR Monte Carlo at every point",
}

#: Exit code for bad input (a malformed file, an out-of-range value), as argparse uses.
EXIT_USAGE = 2

log = logging.getLogger("rmipp")


def _command_module(name: str):
    """The module of sub-command ``name``, or None when it is not there (yet)."""
    try:
        return importlib.import_module(f"rmipp.sim.commands.{name}")
    except ModuleNotFoundError as exc:
        if exc.name != f"rmipp.sim.commands.{name}":
            raise
        return None


def _chosen(argv: Sequence[str]) -> str | None:
    """The sub-command named in ``argv`` (the first word that is not an option), if known."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in COMMANDS else None


class _Version(argparse.Action):
    """``--version``: the installed distribution's version (``rmipp.__version__``)."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs: object) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="print the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *args: object) -> None:
        from rmipp import __version__

        print(f"rmipp {__version__}")
        parser.exit()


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


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser; given ``argv``, only the sub-command it names gets its options (and its
    module is the only one loaded); without, every sub-command does."""
    parser = argparse.ArgumentParser(
        prog="rmipp",
        description="Resilient multi-robot informative path planning.",
    )
    _add_common(parser, False)
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    chosen = None if argv is None else _chosen(argv)
    for name, text in COMMANDS.items():
        if argv is not None and name != chosen:  # listed in --help, never parsed
            sub.add_parser(name, help=text, description=text)
            continue
        module = _command_module(name)
        if module is None:
            continue
        cmd = sub.add_parser(module.NAME, help=text, description=module.HELP)
        _add_common(cmd, argparse.SUPPRESS)  # also accepted after the sub-command
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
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
