"""Standard normal draws of one Generator taken in blocks, consumed one at a time.

A robot's odometry draws five standard normals at every control tick from its own stream.
Asking numpy for them five at a time costs more in call overhead than in arithmetic, so the
team driver (:mod:`rmipp.sim.physics.team_drive`) draws a block of them at once and
consumes it in order. numpy's ``Generator.standard_normal(k)`` fills its array by k successive
draws of the same ziggurat sampler, so the values are those of k calls of size 1 (checked in
``tests/sim/physics/test_normals.py``). :meth:`BufferedNormals.sync` then puts the Generator in
exactly the state it would have had after drawing only the values that were used: the state
saved before the block is restored and the used count drawn again. Whoever draws from the
Generator next sees the same stream as without the buffer.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["BufferedNormals"]


class BufferedNormals:
    """Blocks of standard normals from ``rng``, with the Generator kept in step on :meth:`sync`.

    Parameters
    ----------
    rng : numpy.random.Generator
        The stream; nobody else may draw from it between :meth:`refill` and :meth:`sync`.
    block : int
        Values per block (> 0).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> buf = BufferedNormals(rng, block=8)
    >>> values = buf.refill(0)
    >>> first = values[:3]
    >>> buf.sync(3)  # three values used: rng is where three single draws would leave it
    """

    def __init__(self, rng: np.random.Generator, block: int = 4096) -> None:
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy Generator, got {rng!r}")
        if int(block) != block or block < 1:
            raise ValueError(f"block must be an integer >= 1, got {block!r}")
        self.rng = rng
        self.block = int(block)
        self._saved: dict[str, Any] | None = None

    def refill(self, used: int) -> np.ndarray:
        """A new block, after syncing ``used`` values of the current one."""
        self.sync(used)
        self._saved = self.rng.bit_generator.state
        return self.rng.standard_normal(self.block)

    def sync(self, used: int) -> None:
        """Leave the Generator as if only ``used`` values of the current block were drawn.

        After this the buffer holds no block (the next :meth:`refill` draws a new one).
        """
        if self._saved is None:
            return
        if not 0 <= used <= self.block:
            raise ValueError(f"used must be in [0, {self.block}], got {used!r}")
        self.rng.bit_generator.state = self._saved
        self._saved = None
        if used:
            self.rng.standard_normal(used)
