"""The ``[fusion]`` table: whether and how the robots fuse their maps (beyond the paper)."""

from rmipp.sim.mission.scenario.values import choice, real, table


@table
class FusionConfig:
    """The ``[fusion]`` table: map fusion at the meetings (``docs/fusion.md``).

    Attributes
    ----------
    method : str
        ``"none"`` (default): the paper; robots share only (s_k, l_k) and keep their own maps,
        and the record holds no fusion fields. ``"naive"``: every robot pools every reading it
        received, as if every robot were honest. ``"resilient"``: every robot convicts and
        screens its peers (:mod:`rmipp.planning.fusion`) and clips the pooled map into the
        trimmed hull of single-peer maps (do no harm). With either method the record adds every
        robot's fused-map scores and the team baselines (centralised honest GP, naive pooling,
        per-location W-MSR).
    threshold : float
        tau, the growth's threshold on the influence statistic, in posterior standard
        deviations (> 0). Default 5.
    noise_factor : float
        The screening's noise standard deviation is this times the GP noise hyperparameter
        (>= 1). Readings are tagged with estimated positions: a localisation error e moves a
        reading by about e s_k / l_k, which the sensor-noise model does not cover, and honest
        peers fail a test calibrated on sensor noise alone. Default 2.
    attack : str
        What the compromised robots send (the adversary suite, ``docs/fusion.md``):
        ``"readings"`` (default): the readings they took (with the paper's false-data
        injection); ``"subthreshold"``: their true readings plus the largest offset the
        screening lets in (:mod:`rmipp.planning.fusion.adversary`); ``"sleeper"``: the same
        offset, but only in the readings of the last area; ``"frame"``: fabricated readings at
        an honest robot's positions carrying its information with the sign flipped and shrunk;
        ``"equivocate"``: two signed versions of each block, an honest one and a lying one, to
        different peers; ``"smooth"``: one smooth bias shared by the colluding attackers,
        tapered to where the honest data are thin; ``"exclusive"``: honest where others sensed,
        biased where the attacker sensed alone (:mod:`rmipp.planning.fusion.attacks`).
    plan_tolerance : float
        A block is admissible only if every reading lies within this distance (metres, > 0) of
        the sender's announced plan for that area; otherwise the sender is convicted. Default
        2.0 (honest readings are tagged with estimated positions along the plan).
    conviction : float
        A peer whose influence statistic against the robot's own and the pilot readings alone
        exceeds this (> 0) is convicted as faulty. Default 10.0.
    """

    method: choice("none", "naive", "resilient") = "none"
    threshold: real(0.0, lo_open=True) = 5.0
    noise_factor: real(1.0) = 2.0
    attack: choice("readings", "subthreshold", "sleeper", "frame", "equivocate", "smooth",
                   "exclusive") = "readings"
    plan_tolerance: real(0.0, lo_open=True) = 2.0
    conviction: real(0.0, lo_open=True) = 10.0
