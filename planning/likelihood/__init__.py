"""Log marginal likelihood of the SE Gaussian process and maximum-likelihood hyperparameters.

The likelihood of the paper's GP model (section II-B, kernel eq. 3) with its analytic gradient
and Hessian (:mod:`~rmipp.planning.likelihood.evaluation`), the lockstep projected Newton
optimiser (:mod:`~rmipp.planning.likelihood.optimiser`) and the bounded fit with warm start and
random restarts that every robot runs on its own readings (Algorithm 1, line 11) before the
resilient consensus on the result (:mod:`~rmipp.planning.likelihood.fit`).

References
----------
C. E. Rasmussen and C. K. I. Williams, *Gaussian Processes for Machine Learning*, MIT Press,
2006: eq. 2.30 (log marginal likelihood), eq. 5.9 (its gradient), section 5.4.1 (fitting).
"""

from rmipp.planning.likelihood.evaluation import log_marginal_likelihood
from rmipp.planning.likelihood.fit import (
    DEFAULT_BOUNDS,
    FitResult,
    fit_hyperparameters,
    variogram_length,
)

__all__ = [
    "DEFAULT_BOUNDS",
    "FitResult",
    "fit_hyperparameters",
    "log_marginal_likelihood",
    "variogram_length",
]
