"""Log marginal likelihood of the SE Gaussian process with its gradient and Hessian.

The paper's GP model (section II-B, kernel eq. 3) with noise: K = s^2 exp(-d^2 / (2 l^2)) +
noise^2 I over the squared distances d^2 of the readings. Derivatives are taken with respect to
theta = (log s, log l[, log noise]). A point is factorised once (:func:`factorise`: kernel,
Cholesky factor, alpha = K^{-1} y, the value); its derivatives (:func:`derivatives`) reuse the
factor, so that a line search pays only for the value at the points it rejects.

With b_i = dK/dtheta_i alpha, the gradient is R&W eq. 5.9,
g_i = 1/2 alpha^T K_i alpha - 1/2 tr(K^{-1} K_i), and the Hessian its derivative (with
dK^{-1} = -K^{-1} K_j K^{-1}),

    H_ij = -b_i^T K^{-1} b_j + 1/2 alpha^T K_ij alpha + 1/2 tr(K^{-1} K_i K^{-1} K_j)
           - 1/2 tr(K^{-1} K_ij).

For the SE kernel K_s = 2 k_e (k_e = K - noise^2 I), K_l = k_e * D with D = d^2 / l^2 (elementwise),
K_noise = 2 noise^2 I, K_ss = 4 k_e, K_sl = 2 K_l, K_ll = k_e * D^2 - 2 K_l, K_nn = 4 noise^2 I,
the other second derivatives zero. Since K^{-1} K_s = 2 (I - noise^2 K^{-1}), every term needs
only K^{-1} (LAPACK potri from the factor) and one matrix product K^{-1} K_l.

References
----------
C. E. Rasmussen and C. K. I. Williams, *Gaussian Processes for Machine Learning*, MIT Press,
2006: eq. 2.30 (log marginal likelihood), eq. 5.9 (its gradient), Algorithm 2.1 (Cholesky).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import LinAlgError, lapack

from rmipp.planning.gp import _LOG_2PI, _MAX_JITTER, Hyperparameters, _data, _sqdist

__all__ = [
    "Factorised",
    "derivatives",
    "factorise",
    "factorise_many",
    "log_marginal_likelihood",
]


@dataclass(eq=False, slots=True)
class Factorised:
    """The covariance of the readings factorised at one hyperparameter point.

    Attributes
    ----------
    signal, length, noise : float
        The point, natural units.
    kernel : ndarray (n, n)
        K = s^2 exp(-d^2 / (2 l^2)) + (noise^2 + jitter) I, C order.
    upper : ndarray (n, n)
        Its upper Cholesky factor U (Fortran order, zero below the diagonal), U^T U = K.
    alpha : ndarray (n,)
        K^{-1} y.
    jitter : float
        Added to the diagonal besides noise^2 because K was not numerically positive definite.
    value : float
        The log marginal likelihood (R&W eq. 2.30).
    """

    signal: float
    length: float
    noise: float
    kernel: NDArray[np.float64]
    upper: NDArray[np.float64]
    alpha: NDArray[np.float64]
    jitter: float
    value: float


def _kernel(d2: NDArray[np.float64], signal: float, length: float,
            noise: float) -> NDArray[np.float64]:
    """K = s^2 exp(-d2 / (2 l^2)) + noise^2 I in one buffer (C order)."""
    n = d2.shape[0]
    k = np.multiply(d2, -0.5 / length**2)
    k += 2.0 * math.log(signal)
    np.exp(k, out=k)
    k.flat[:: n + 1] += noise**2
    return k


def _upper_cholesky(k: NDArray[np.float64],
                    scale: float) -> tuple[NDArray[np.float64], float]:
    """Upper factor U (Fortran, clean) of the symmetric C-order ``k``, with jitter on failure.

    ``k.T`` is the same matrix in Fortran order, so LAPACK reads it without a transposing copy.
    Jitter ``eps * scale`` (``scale``: the mean diagonal) for eps = 1e-10, ..., 1e-4 as in
    :func:`rmipp.planning.gp._robust_cholesky`; ``k`` is not modified.
    """
    n = k.shape[0]
    if not math.isfinite(scale) or scale <= 0.0:
        raise LinAlgError(f"matrix diagonal mean {scale}: expected positive and finite")
    jitter, eps = 0.0, 1e-10
    while True:
        kk = k
        if jitter:
            kk = k.copy()
            kk.flat[:: n + 1] += jitter
        upper, info = lapack.dpotrf(kk.T, lower=0, clean=1)
        if info == 0:
            return upper, jitter
        if eps > _MAX_JITTER:
            raise LinAlgError(f"covariance not positive definite even with jitter {jitter:.3g}")
        jitter = eps * scale
        eps *= 10.0


def factorise(d2: NDArray[np.float64], y: NDArray[np.float64], signal: float, length: float,
              noise: float) -> Factorised:
    """Kernel, Cholesky factor, alpha and log marginal likelihood at one point.

    Raises LinAlgError if K is not positive definite even with jitter.
    """
    n = y.shape[0]
    k = _kernel(d2, signal, length, noise)
    upper, jitter = _upper_cholesky(k, signal**2 + noise**2)
    if jitter:
        k.flat[:: n + 1] += jitter
    alpha, info = lapack.dpotrs(upper, y, lower=0)
    if info != 0:
        raise LinAlgError(f"potrs failed with info={info}")
    value = -0.5 * float(y @ alpha) - float(np.log(np.diag(upper)).sum()) - 0.5 * n * _LOG_2PI
    return Factorised(signal, length, noise, k, upper, alpha, jitter, value)


def factorise_many(d2: NDArray[np.float64], y: NDArray[np.float64],
                   points: NDArray[np.float64]) -> list[Factorised | None]:
    """:func:`factorise` at every row ``(signal, length, noise)`` of ``points``; None where the
    covariance cannot be factorised or the value is not finite.

    One LAPACK potrf per point, called in turn: numpy's stacked ``linalg.cholesky`` copies every
    matrix in and out and measured slower from about 100 points on.
    """
    out: list[Factorised | None] = []
    for signal, length, noise in np.asarray(points, dtype=float).tolist():
        try:
            fac = factorise(d2, y, signal, length, noise)
        except LinAlgError:
            out.append(None)
            continue
        out.append(fac if math.isfinite(fac.value) else None)
    return out


def derivatives(
    fac: Factorised, d2: NDArray[np.float64], y: NDArray[np.float64], *, fit_noise: bool,
    hessian: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Gradient (R&W eq. 5.9) and, if ``hessian``, Hessian of the log marginal likelihood.

    With respect to ``(log s, log l[, log noise])`` at the point ``fac`` was factorised at
    (see the module docstring for the formulas). Cost: one potri (2/3 n^3) for the gradient, one
    matrix product (2 n^3) more for the Hessian, besides O(n^2) passes.
    """
    n = y.shape[0]
    kinv_upper, info = lapack.dpotri(fac.upper, lower=0)
    if info != 0:
        raise LinAlgError(f"potri failed with info={info}")
    alpha = fac.alpha
    m = fac.kernel * d2  # M = l^2 K_l = k_e * d^2 (the diagonal of d^2 is zero)
    m_alpha = m @ alpha
    vn = fac.noise**2
    vd = vn + fac.jitter  # K = k_e + vd I exactly as factorised
    l2 = fac.length**2
    if not hessian:
        kinv_lower = kinv_upper.T  # C order: the lower triangle of K^{-1}, zero above
        y_a, a_a, a_m_a = (np.stack((y, alpha, m_alpha)) @ alpha).tolist()
        tr_k = float(np.trace(kinv_lower))
        # M is symmetric with a zero diagonal: tr(K^{-1} M) = 2 sum(tril(K^{-1}) * M).
        tr_km = 2.0 * float(np.vdot(kinv_lower, m))
    else:
        kinv = kinv_upper + kinv_upper.T  # the full symmetric K^{-1}, its diagonal twice
        kinv.flat[:: n + 1] *= 0.5
        q = m * d2  # Q = l^4 k_e * D^2
        vectors = np.stack((y, alpha, m_alpha, q @ alpha))
        y_a, a_a, a_m_a, a_q_a = (vectors @ alpha).tolist()
        solved = kinv @ vectors[1:3].T  # K^{-1} alpha, K^{-1} M alpha
        (a_k_a, ma_k_a), (_, ma_k_ma) = (vectors[1:3] @ solved).tolist()
        p_m = kinv @ m  # P = l^2 K^{-1} K_l
        tr_k = float(np.trace(kinv))
        tr_km = float(np.vdot(kinv, m))
        tr_kp = float(np.vdot(kinv, p_m))  # tr(K^{-1} P)
        tr_pp = float(np.einsum("ij,ji->", p_m, p_m))  # tr(P P)
        fro_k = float(np.vdot(kinv, kinv))  # tr(K^{-2})
        tr_kq = float(np.vdot(kinv, q))
    grad = [y_a - vd * a_a - n + vd * tr_k, 0.5 * (a_m_a - tr_km) / l2]
    if fit_noise:
        grad.append(vn * (a_a - tr_k))
    if not hessian:
        return np.array(grad), None
    # H = -T1 + (T2 + T3 - T4) / 2 with T1 = b_i^T K^{-1} b_j, T2 = alpha^T K_ij alpha,
    # T3 = tr(K^{-1} K_i K^{-1} K_j), T4 = tr(K^{-1} K_ij); for (s, s):
    t1 = 4.0 * (y_a - 2.0 * vd * a_a + vd**2 * a_k_a)
    t2 = 4.0 * (y_a - vd * a_a)
    t3 = 4.0 * (n - 2.0 * vd * tr_k + vd**2 * fro_k)
    t4 = 4.0 * (n - vd * tr_k)
    h_ss = -t1 + 0.5 * (t2 + t3 - t4)
    # (s, l): T2 = 2 a_m_a / l^2 and T4 = 2 tr_km / l^2 cancel against part of T3.
    h_sl = (-2.0 * (a_m_a - vd * ma_k_a) + a_m_a - vd * tr_kp) / l2
    h_ll = -ma_k_ma / l2**2 + 0.5 * (a_q_a + tr_pp - tr_kq) / l2**2 + (tr_km - a_m_a) / l2
    if not fit_noise:
        return np.array(grad), np.array([[h_ss, h_sl], [h_sl, h_ll]])
    h_sn = -4.0 * vn * (a_a - vd * a_k_a) + 2.0 * vn * (tr_k - vd * fro_k)
    h_ln = vn * (tr_kp - 2.0 * ma_k_a) / l2
    h_nn = -4.0 * vn**2 * a_k_a + 2.0 * (vn * a_a + vn**2 * fro_k - vn * tr_k)
    hess = np.array([[h_ss, h_sl, h_sn], [h_sl, h_ll, h_ln], [h_sn, h_ln, h_nn]])
    return np.array(grad), hess


def log_marginal_likelihood(
    x: ArrayLike,
    y: ArrayLike,
    hyper: Hyperparameters,
    *,
    gradient: bool = False,
    hessian: bool = False,
    fit_noise: bool = True,
) -> float | tuple[float, NDArray[np.float64]] | tuple[
        float, NDArray[np.float64], NDArray[np.float64]]:
    """Log marginal likelihood of the zero-mean SE GP (R&W eq. 2.30), optionally with derivatives.

    log p(y | X) = -1/2 y^T K^{-1} y - sum(log diag L) - n/2 log(2 pi), K = K_AA + noise^2 I,
    with log det K = 2 sum(log diag L) from the Cholesky factor L.

    Parameters
    ----------
    x : array_like, shape (n, 2)
    y : array_like, shape (n,)
    hyper : Hyperparameters
    gradient : bool
        Also return the gradient (R&W eq. 5.9) with respect to
        ``(log signal, log length[, log noise])``.
    hessian : bool
        Also return the Hessian with respect to the same variables (implies ``gradient``).
    fit_noise : bool
        Whether the derivatives include the log-noise component (length 3) or not (length 2).

    Returns
    -------
    float, (float, gradient) or (float, gradient, hessian)

    Raises
    ------
    LinAlgError
        If K is not positive definite even with jitter.
    """
    px, vy = _data(x, y)
    p = 3 if fit_noise else 2
    if px.shape[0] == 0:
        if hessian:
            return 0.0, np.zeros(p), np.zeros((p, p))
        return (0.0, np.zeros(p)) if gradient else 0.0
    d2 = _sqdist(px, px)
    fac = factorise(d2, vy, hyper.signal, hyper.length, hyper.noise)
    if not (gradient or hessian):
        return fac.value
    grad, hess = derivatives(fac, d2, vy, fit_noise=fit_noise, hessian=hessian)
    if hessian:
        assert hess is not None
        return fac.value, grad, hess
    return fac.value, grad
