"""Exact batch form of recursive weighted least squares (:ref:`theory §4 <theory-4>`).

The recursion started from ``theta0``, ``P0 = delta*I`` minimises, after N samples,

.. math::

    V_N(\\theta) = \\sum_{k=1}^{N} \\lambda^{N-k}\\alpha_k\\,(y_k - \\varphi_k^T\\theta)^2
                 + \\lambda^N (\\theta - \\theta_0)^T P_0^{-1} (\\theta - \\theta_0)
               = \\lVert A\\theta - b \\rVert^2

with the weighted, prior-augmented system

.. math::

    A = \\begin{bmatrix} \\sqrt{c_k}\\,\\varphi_k^T \\\\ \\sqrt{\\lambda^N/\\delta}\\, I
        \\end{bmatrix},\\quad
    b = \\begin{bmatrix} \\sqrt{c_k}\\, y_k \\\\ \\sqrt{\\lambda^N/\\delta}\\,\\theta_0
        \\end{bmatrix},\\quad c_k = \\lambda^{N-k}\\alpha_k .

Both solvers reduce it to an upper-triangular ``R`` (n x n) and ``z`` with
``V(theta) = ||R theta - z||^2 + const``; then ``theta = R^-1 z`` and the recursion's covariance
is ``P_N = (A'A)^-1 = R^-1 R^-T``.

* ``"qr"``: Householder QR of ``[A | b]`` (LAPACK ``geqrf``); ``R`` and ``z`` are its leading
  block and last column. Backward stable; about ``2 m n^2`` flops.
* ``"seminormal"``: ``R`` is the Cholesky factor of ``A'A`` (BLAS ``syrk``, half the flops of
  QR), and the solution is refined twice with residuals of the original rows (corrected
  semi-normal equations, Björck, *Numerical Methods for Least Squares Problems*, SIAM 1996,
  section 6.6.5). It matches QR to rounding error while ``cond(A) << 1/sqrt(eps) = 6.7e7``;
  the prior rows bound ``cond(A)`` by ``||A|| sqrt(delta/lambda^N)``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from threadpoolctl import threadpool_limits

__all__ = ["BATCH_SOLVERS", "reduce_batch", "solve_batch"]

BATCH_SOLVERS = ("qr", "seminormal")

#: Refinement steps of the corrected semi-normal equations.
_REFINEMENT_STEPS = 2


def _row_scales(weights: np.ndarray, lam: float, delta: float) -> tuple[np.ndarray, float]:
    """sqrt(lambda^(N-k) alpha_k) for k = 1..N and sqrt(lambda^N / delta), via logarithms."""
    n_rows = weights.size
    log_lam = np.log(lam)
    age = np.arange(n_rows - 1, -1, -1, dtype=np.float64)
    scales = np.exp(0.5 * (age * log_lam + np.log(weights)))
    prior = float(np.exp(0.5 * (n_rows * log_lam - np.log(delta))))
    return scales, prior


def reduce_batch(Phi: np.ndarray, y: np.ndarray, weights: np.ndarray, lam: float, delta: float,
                 theta0: np.ndarray, solver: str = "qr") -> tuple[np.ndarray, np.ndarray]:
    """Triangular reduction ``(R, z)`` of the weighted prior-augmented system (no validation).

    ``Phi`` is (N, n) float64, ``y`` and ``weights`` (N,), ``theta0`` (n,); ``lam`` in (0, 1],
    ``delta > 0``. Returns ``R`` upper triangular (n, n) and ``z`` (n,).
    """
    n = Phi.shape[1]
    scales, prior = _row_scales(weights, lam, delta)
    if solver == "qr":
        aug = np.empty((Phi.shape[0] + n, n + 1), order="F")
        np.multiply(Phi, scales[:, None], out=aug[:-n, :n])
        aug[:-n, n] = scales * y
        aug[-n:, :n] = np.diag(np.full(n, prior))
        aug[-n:, n] = prior * theta0
        # One BLAS thread, as for potrf below: OpenBLAS's threaded geqrf of a tall (N, 21)
        # system is 3-7x slower than one thread when the cores are shared (N = 15,000 to
        # 100,000 on 2 cores at load 5)
        with threadpool_limits(1, user_api="blas"):
            rr = sla.qr(aug, mode="r", overwrite_a=True, check_finite=False)[0]
        return np.triu(rr[:n, :n]), rr[:n, n].copy()
    gram, h = _normal_equations(Phi, y, scales, prior, theta0)
    # One BLAS thread for the factorisation: it is a tenth of the syrk's flops, and OpenBLAS's
    # threaded potrf slows down 10-25x when the cores are shared (measured on 2 loaded cores).
    with threadpool_limits(1, user_api="blas"):
        R = sla.cholesky(gram, lower=False, overwrite_a=True, check_finite=False)
    z = sla.solve_triangular(R, h, trans="T", check_finite=False)
    return R, z


def _normal_equations(Phi, y, scales, prior, theta0):
    # Unit row scales (no forgetting, unit weights) need no scaled copy of Phi. The Gram matrix
    # is the syrk of the (n, N) transpose, a Fortran-ordered view of the C-ordered rows: no copy.
    weighted = Phi if np.all(scales == 1.0) else Phi * scales[:, None]
    gram = sla.blas.dsyrk(1.0, weighted.T, trans=0, lower=0)
    gram[np.diag_indices_from(gram)] += prior * prior
    h = weighted.T @ (scales * y) + prior * prior * theta0
    return gram, h


def solve_batch(Phi: np.ndarray, y: np.ndarray, weights: np.ndarray, lam: float, delta: float,
                theta0: np.ndarray, solver: str = "qr") -> tuple[np.ndarray, np.ndarray]:
    """Minimiser of ``V_N`` and the factor ``R`` (``P_N = R^-1 R^-T``); no validation."""
    R, z = reduce_batch(Phi, y, weights, lam, delta, theta0, solver)
    theta = sla.solve_triangular(R, z, check_finite=False)
    if solver == "seminormal":
        scales, prior = _row_scales(weights, lam, delta)
        for _ in range(_REFINEMENT_STEPS):
            r_data = scales * (y - Phi @ theta)
            r_prior = prior * (theta0 - theta)
            rhs = (Phi.T @ (scales * r_data)) + prior * r_prior
            theta = theta + sla.cho_solve((R, False), rhs, check_finite=False)
    return theta, R
