"""Map fusion: every robot builds one map of the whole world from its peers' readings.

The paper (Wehbe & Williams, section IV) shares only the hyperparameters (s_k, l_k); each
robot's map is built from its own readings. This sub-package fuses the readings themselves and
stays resilient to an F-total attacker. One concept per module:

- :mod:`.gain`: the GP posterior mean as a linear map of the data (gain matrix) and its
  variance, for any set of sources, memoised by set;
- :mod:`.screening`: the leave-up-to-F-out influence test and the resilient fused map;
- :mod:`.pointwise`: per-location W-MSR on the robots' predicted means, the baseline that fails;
- :mod:`.adversary`: the attacker designed against the screening (largest offset it lets in);
- :mod:`.exchange`: who receives whose readings over the meeting's graph, and the bytes sent.
"""

from __future__ import annotations

from rmipp.planning.fusion.adversary import subthreshold_scale
from rmipp.planning.fusion.exchange import BYTES_PER_READING, HEADER_BYTES, flood
from rmipp.planning.fusion.gain import GainCache, Source
from rmipp.planning.fusion.pointwise import pointwise_wmsr
from rmipp.planning.fusion.screening import Screening, influence, screen

__all__ = [
    "BYTES_PER_READING",
    "HEADER_BYTES",
    "GainCache",
    "Screening",
    "Source",
    "flood",
    "influence",
    "pointwise_wmsr",
    "screen",
    "subthreshold_scale",
]
