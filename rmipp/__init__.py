"""rmipp: resilient multi-robot informative path planning.

One import namespace for the distribution. The three layers live in the repository's top-level
folders and install beneath this package (``pyproject.toml`` maps them with ``package-dir``):

- :mod:`rmipp.resilience` (``resilience/``): pure math on directed graphs;
- :mod:`rmipp.planning` (``planning/``): GP learning, information, grid, paths, meetings;
- :mod:`rmipp.sim` (``sim/``): physics, mission, experiments and the command line;
- :mod:`rmipp.scenarios` (``scenarios/``): the shipped scenario files, by name.

Imports run one way: ``sim`` -> ``planning`` -> ``resilience``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("rmipp")
except PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
