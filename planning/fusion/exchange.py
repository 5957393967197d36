"""Who receives whose readings at a meeting, and the bytes every link carries.

Readings travel as signed *blocks*: one block per originator per meeting (the readings it took
in that area). A relay can drop a block but not alter it undetected (each block carries the
originator's signature), the standard authenticated-message assumption of Byzantine broadcast
(Dolev & Strong, SIAM J. Comput. 1983). At a meeting, every robot first advertises which blocks
it holds (a digest), then sends each out-neighbour of the meeting's communication graph the
blocks that neighbour lacks; honest robots relay everything they hold, compromised robots send
only their own blocks (the worst case for the honest robots: they relay nothing). The exchange is
repeated until nothing new moves (multi-hop flooding over the union of the realised graphs,
which the retry protocol made (F+1, F+1)-robust).

Sizes: a reading is an (x, y) position and a value, three float32 numbers (12 bytes); a block
adds a header of originator, meeting, count and a 64-byte signature; the digest is one bit per
known block, rounded up to bytes, with the same header.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["BYTES_PER_READING", "HEADER_BYTES", "block_bytes", "flood"]

#: (x, y, value) as float32.
BYTES_PER_READING = 12
#: originator (1) + meeting (1) + count (2) + signature (64).
HEADER_BYTES = 68


def block_bytes(readings: int) -> int:
    """Bytes of one block of ``readings`` readings."""
    return HEADER_BYTES + BYTES_PER_READING * int(readings)


def flood(
    holdings: Sequence[set[Hashable]],
    adjacency: ArrayLike,
    sizes: Mapping[Hashable, int],
    origin: Mapping[Hashable, int],
    relays: ArrayLike,
) -> tuple[list[set[Hashable]], NDArray[np.int64]]:
    """Flood blocks over ``adjacency`` until no link has anything new to carry.

    Parameters
    ----------
    holdings : per robot, the block ids it holds before the meeting (its own included).
    adjacency : (n, n) bool, ``adjacency[u, v]``: v hears u.
    sizes : bytes of every block id.
    origin : originating robot of every block id.
    relays : (n,) bool, robots that forward blocks of others (honest ones).

    Returns
    -------
    holdings : per robot, the blocks held after the meeting.
    link_bytes : (n, n) int, bytes sent over every link u -> v (digests included).
    """
    adj = np.asarray(adjacency, dtype=bool).copy()
    n = len(holdings)
    if adj.shape != (n, n):
        raise ValueError(f"adjacency has shape {adj.shape}: expected ({n}, {n})")
    np.fill_diagonal(adj, False)
    relay = np.asarray(relays, dtype=bool).ravel()
    if relay.shape != (n,):
        raise ValueError(f"relays has shape {relay.shape}: expected ({n},)")
    held = [set(h) for h in holdings]
    known = len(sizes)
    digest = HEADER_BYTES + (known + 7) // 8
    link = np.zeros((n, n), dtype=np.int64)
    link[adj] += digest
    changed = True
    while changed:
        changed = False
        before = [set(h) for h in held]
        for u in range(n):
            offer = before[u] if relay[u] else {b for b in before[u] if origin[b] == u}
            for v in np.flatnonzero(adj[u]):
                new = offer - held[v]
                if new:
                    link[u, v] += sum(int(sizes[b]) for b in new)
                    held[v] |= new
                    changed = True
    return held, link
