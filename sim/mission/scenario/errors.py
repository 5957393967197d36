"""The error a scenario that cannot be used raises, with every problem found."""

from __future__ import annotations

from collections.abc import Iterable

#: At most this many problems are kept and shown; the rest are counted in one last line.
MAX_PROBLEMS = 30


class ScenarioError(ValueError):
    """A scenario that cannot be used, with every problem found.

    Attributes
    ----------
    problems : list of str
        One entry per problem, each ``"<dotted key>: <what is wrong and what was expected>"``;
        at most :data:`MAX_PROBLEMS` of them, then one ``"... and N more problems"`` line.
    count : int
        The number of problems found (also those left out of ``problems``).
    source : str
        The file (or ``"<string>"``) the scenario came from.
    """

    def __init__(
        self, problems: Iterable[str], source: str = "<string>", count: int | None = None
    ) -> None:
        kept: list[str] = []
        seen = 0
        for problem in problems:
            seen += 1
            if len(kept) < MAX_PROBLEMS:
                kept.append(problem)
        self.count = max(seen, count or 0)
        if self.count > len(kept):
            kept.append(f"... and {self.count - len(kept)} more problems")
        self.problems: list[str] = kept
        self.source = source
        if self.count == 1:
            message = f"{source}: {self.problems[0]}"
        else:
            lines = "\n".join(f"  {p}" for p in self.problems)
            message = f"{source}: {self.count} problems:\n{lines}"
        super().__init__(message)
