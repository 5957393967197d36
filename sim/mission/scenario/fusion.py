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
        received, as if every robot were honest. ``"resilient"``: every robot screens its peers'
        readings with the leave-up-to-F-out influence test (:mod:`rmipp.planning.fusion`)
        before pooling them. With either method the record adds every robot's fused-map scores
        and the team baselines (centralised honest GP, naive pooling, per-location W-MSR).
    threshold : float
        tau, the influence test's threshold in posterior standard deviations (> 0). Default 5.
    noise_factor : float
        The screening's noise standard deviation is this times the GP noise hyperparameter
        (>= 1). Readings are tagged with estimated positions: a localisation error e moves a
        reading by about e s_k / l_k, which the sensor-noise model does not cover, and honest
        peers fail a test calibrated on sensor noise alone. Default 2.
    attack : str
        What the compromised robots send: ``"readings"`` (default): the readings they took
        (with the paper's false-data injection); ``"subthreshold"``: their true readings plus
        the largest offset the screening lets in (:mod:`rmipp.planning.fusion.adversary`);
        ``"sleeper"``: the same offset, but only in the readings of the last area (honest until
        the last meeting).
    """

    method: choice("none", "naive", "resilient") = "none"
    threshold: real(0.0, lo_open=True) = 5.0
    noise_factor: real(1.0) = 2.0
    attack: choice("readings", "subthreshold", "sleeper") = "readings"
