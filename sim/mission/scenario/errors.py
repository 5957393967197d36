"""The error a scenario that cannot be used raises, with every problem found."""

from __future__ import annotations

from collections.abc import Iterable


class ScenarioError(ValueError):
    """A scenario that cannot be used, with every problem found.

    Attributes
    ----------
    problems : list of str
        One entry per problem, each ``"<dotted key>: <what is wrong and what was expected>"``.
    source : str
        The file (or ``"<string>"``) the scenario came from.
    """

    def __init__(self, problems: Iterable[str], source: str = "<string>") -> None:
        self.problems: list[str] = list(problems)
        self.source = source
        if len(self.problems) == 1:
            message = f"{source}: {self.problems[0]}"
        else:
            lines = "\n".join(f"  {p}" for p in self.problems)
            message = f"{source}: {len(self.problems)} problems:\n{lines}"
        super().__init__(message)
