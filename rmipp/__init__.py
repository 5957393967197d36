"""rmipp: resilient multi-robot informative path planning.

One import namespace for the distribution. The three layers live in the repository's top-level
folders and install beneath this package (``pyproject.toml`` maps them with ``package-dir``):

- :mod:`rmipp.resilience` (``resilience/``): pure math on directed graphs;
- :mod:`rmipp.planning` (``planning/``): GP learning, information, grid, paths, meetings;
- :mod:`rmipp.sim` (``sim/``): physics, mission, experiments and the command line;
- :mod:`rmipp.scenarios` (``scenarios/``): the shipped scenario files, by name.

Imports run one way: ``sim`` -> ``planning`` -> ``resilience``.
"""

from typing import Any

__all__ = ["__version__"]


def __getattr__(name: str) -> Any:
    """``__version__``: the installed distribution's version, read on first access (reading the
    package metadata costs tens of milliseconds that no other command needs)."""
    if name != "__version__":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        found = version("rmipp")
    except PackageNotFoundError:  # imported from a source tree that was never installed
        found = "0+unknown"
    globals()["__version__"] = found
    return found
