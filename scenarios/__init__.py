"""The shipped scenario files, by name.

The ``*.toml`` files beside this module travel with the package (package data), so that
``rmipp run quickstart`` works wherever rmipp is installed. A scenario's name is its file name
without ``.toml``; its one-line description is the file's ``description`` key.
"""

from __future__ import annotations

import difflib
import tomllib
from importlib import resources
from pathlib import Path

__all__ = ["description", "directory", "names", "path", "resolve"]


def directory() -> Path:
    """The folder that holds the shipped scenario files."""
    return Path(str(resources.files(__name__)))


def names() -> list[str]:
    """The shipped scenarios' names, sorted."""
    return sorted(p.stem for p in directory().glob("*.toml") if p.is_file())


def path(name: str) -> Path:
    """The file of the shipped scenario ``name`` (``"quickstart"`` or ``"quickstart.toml"``).

    Raises
    ------
    ValueError
        When no shipped scenario has that name; the message lists the names.
    """
    stem = name.removesuffix(".toml")
    candidate = directory() / f"{stem}.toml"
    if stem and "/" not in stem and "\\" not in stem and candidate.is_file():
        return candidate
    known = names()
    close = difflib.get_close_matches(stem, known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ValueError(
        f"{name!r} is neither a scenario file nor a shipped scenario{hint} "
        f"(shipped: {', '.join(known)}; `rmipp scenarios` describes them)"
    )


def resolve(spec: str | Path) -> Path:
    """A scenario argument as a file: an existing path as given, else a shipped name."""
    given = Path(spec)
    if given.exists():
        return given
    return path(str(spec))


def description(name: str) -> str:
    """The ``description`` of the shipped scenario ``name`` ('' when the file has none)."""
    with path(name).open("rb") as handle:
        try:
            text = tomllib.load(handle).get("description", "")
        except tomllib.TOMLDecodeError:
            return ""
    return text if isinstance(text, str) else ""
