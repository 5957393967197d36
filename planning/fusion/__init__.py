"""Map fusion: every robot builds one map of the whole world from its peers' readings.

The paper (Wehbe & Williams, section IV) shares only the hyperparameters (s_k, l_k); each
robot's map is built from its own readings. This sub-package fuses the readings themselves and
stays resilient to an F-total attacker (the design, its proof and the measurements:
``docs/fusion.md``). One concept per module:

- :mod:`.gain`: the GP posterior mean as a linear map of the data (gain matrix) and its
  variance, for any set of sources, memoised by set;
- :mod:`.exchange`: signed, content-hashed block versions flooded over the meeting's graph, the
  bytes sent, and equivocation as evidence;
- :mod:`.admissibility`: readings bound to the sender's announced plan and area;
- :mod:`.screening`: convictions, growth from trusted data and disputes (the pooled peers);
- :mod:`.hull`: do no harm, the fused map clipped into the trimmed hull of single-peer maps;
- :mod:`.team`: one robot's view of what it holds, and its screening;
- :mod:`.pointwise`: per-location W-MSR on the robots' predicted means, the baseline that fails;
- :mod:`.adversary`: the largest offset the screening admits (the scale of the designed attacks);
- :mod:`.attacks`, :mod:`.suite`: the adversary suite and its crafting for one mission.
"""

from __future__ import annotations

from rmipp.planning.fusion.adversary import subthreshold_scale
from rmipp.planning.fusion.exchange import (
    BYTES_PER_READING,
    HEADER_BYTES,
    content_digest,
    equivocators,
    flood,
)
from rmipp.planning.fusion.gain import GainCache, Source
from rmipp.planning.fusion.hull import clip_to_hull, trimmed_hull
from rmipp.planning.fusion.pointwise import pointwise_wmsr
from rmipp.planning.fusion.screening import Screening, influence, screen

__all__ = [
    "BYTES_PER_READING",
    "HEADER_BYTES",
    "GainCache",
    "Screening",
    "Source",
    "clip_to_hull",
    "content_digest",
    "equivocators",
    "flood",
    "influence",
    "pointwise_wmsr",
    "screen",
    "subthreshold_scale",
    "trimmed_hull",
]
