"""Who receives whose readings at a meeting, and the bytes every link carries.

Readings travel as signed *blocks*: one block per originator per meeting (the readings it took
in that area). A relay can drop a block but not alter it undetected (each block carries the
originator's signature), the standard authenticated-message assumption of Byzantine broadcast
(Dolev & Strong, SIAM J. Comput. 1983). A signature does not stop the *originator* from signing
two different blocks for one meeting and sending them to different peers (equivocation;
Lamport, Shostak & Pease 1982). So every block is named by its *version*
``(originator, meeting, digest)``, the digest a hash of its content (:func:`content_digest`),
and at a meeting every robot first advertises the versions it holds; it then sends each
out-neighbour of the meeting's communication graph the versions that neighbour lacks. Two
versions of one (originator, meeting) are a proof, checkable by anyone, that the originator
signed both: :func:`equivocators`. With ``digests="presence"`` (the scheme before content
digests) a robot advertises only which (originator, meeting) it holds, so it never takes a
second version and an equivocation is never seen; the option is kept to measure exactly that.

Honest robots relay everything they hold; compromised robots relay nothing of others (the worst
case for the honest robots) and send their own versions as they like (``sends``). The exchange
is repeated until nothing new moves (multi-hop flooding over the union of the realised graphs,
which the retry protocol made (F+1, F+1)-robust).

Sizes: a reading is an (x, y) position and a value, three float32 numbers (12 bytes); a block
adds a header of originator, meeting, count and a 64-byte signature. A content digest lists
every version known at the meeting (2 bytes of name and 16 of hash each) after the same header;
a presence digest is one bit per known (originator, meeting).
"""

from __future__ import annotations

import hashlib
from collections.abc import Hashable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "BYTES_PER_READING",
    "DIGESTS",
    "DIGEST_ENTRY_BYTES",
    "HEADER_BYTES",
    "block_bytes",
    "content_digest",
    "equivocators",
    "flood",
]

#: (x, y, value) as float32.
BYTES_PER_READING = 12
#: originator (1) + meeting (1) + count (2) + signature (64).
HEADER_BYTES = 68
#: one version in a content digest: originator and meeting (2) + 16 bytes of SHA-256.
DIGEST_ENTRY_BYTES = 18
DIGESTS = ("content", "presence")

#: A block's version: (originator, meeting, digest).
Version = tuple[int, int, Hashable]


def block_bytes(readings: int) -> int:
    """Bytes of one block of ``readings`` readings."""
    return HEADER_BYTES + BYTES_PER_READING * int(readings)


def content_digest(x: ArrayLike, y: ArrayLike) -> str:
    """The first 16 bytes (hex) of the SHA-256 of a block's readings as sent (float32)."""
    xs = np.ascontiguousarray(np.asarray(x, dtype=np.float32).reshape(-1, 2))
    ys = np.ascontiguousarray(np.asarray(y, dtype=np.float32).ravel())
    if xs.shape[0] != ys.shape[0]:
        raise ValueError(f"{xs.shape[0]} positions for {ys.shape[0]} values")
    h = hashlib.sha256(xs.tobytes())
    h.update(ys.tobytes())
    return h.hexdigest()[:32]


def equivocators(held: set[Version] | Sequence[Version]) -> set[int]:
    """Originators of which ``held`` contains two versions for one meeting."""
    seen: dict[tuple[int, int], Hashable] = {}
    out = set()
    for origin, meeting, digest in held:
        other = seen.setdefault((origin, meeting), digest)
        if other != digest:
            out.add(origin)
    return out


def flood(
    holdings: Sequence[set[Version]],
    adjacency: ArrayLike,
    sizes: Mapping[Version, int],
    relays: ArrayLike,
    *,
    digests: str = "content",
    sends: Mapping[int, Mapping[int, set[Version]]] | None = None,
) -> tuple[list[set[Version]], NDArray[np.int64]]:
    """Flood block versions over ``adjacency`` until no link has anything new to carry.

    Parameters
    ----------
    holdings : per robot, the versions it holds before the meeting (its own included).
    adjacency : (n, n) bool, ``adjacency[u, v]``: v hears u.
    sizes : bytes of every version.
    relays : (n,) bool, robots that forward what they hold (honest ones).
    digests : ``"content"`` (versions are told apart) or ``"presence"`` (a robot that holds a
        version of (originator, meeting) takes no other; module docstring).
    sends : for robots that do not relay, ``sends[u][v]``: the versions u offers v (default:
        the versions u holds that it originated).

    Returns
    -------
    holdings : per robot, the versions held after the meeting.
    link_bytes : (n, n) int, bytes sent over every link u -> v (digests included).

    Notes
    -----
    Round by round, every robot offers what it held at the start of the round; in presence mode
    a receiver takes, of several versions of one block arriving in one round, the one from the
    lowest-numbered sender (then the smallest digest).
    """
    if digests not in DIGESTS:
        raise ValueError(f"digests={digests!r}: expected one of {DIGESTS}")
    adj = np.asarray(adjacency, dtype=bool).copy()
    n = len(holdings)
    if adj.shape != (n, n):
        raise ValueError(f"adjacency has shape {adj.shape}: expected ({n}, {n})")
    np.fill_diagonal(adj, False)
    relay = np.asarray(relays, dtype=bool).ravel()
    if relay.shape != (n,):
        raise ValueError(f"relays has shape {relay.shape}: expected ({n},)")
    held = [set(h) for h in holdings]
    if digests == "content":
        digest = HEADER_BYTES + DIGEST_ENTRY_BYTES * len(sizes)
    else:
        digest = HEADER_BYTES + (len({v[:2] for v in sizes}) + 7) // 8
    link = np.zeros((n, n), dtype=np.int64)
    link[adj] += digest
    changed = True
    while changed:
        changed = False
        before = [set(h) for h in held]
        for v in range(n):
            names = {b[:2] for b in held[v]}
            for u in np.flatnonzero(adj[:, v]):
                u = int(u)
                if relay[u]:
                    offer = before[u]
                elif sends is not None and u in sends:
                    offer = set(sends[u].get(v, set()))
                else:
                    offer = {b for b in before[u] if b[0] == u}
                new = offer - held[v]
                if digests == "presence":
                    new = {b for b in sorted(new, key=repr) if b[:2] not in names}
                    keep: dict[tuple[int, int], Version] = {}
                    for b in sorted(new, key=repr):
                        keep.setdefault(b[:2], b)
                    new = set(keep.values())
                    names |= set(keep)
                if new:
                    link[u, v] += sum(int(sizes[b]) for b in new)
                    held[v] |= new
                    changed = True
    return held, link
