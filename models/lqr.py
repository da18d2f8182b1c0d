"""Linear-quadratic regulator with a cross term, the paper's eqs (9)-(11).

Minimises ``J = ∫ xᵀQx + 2xᵀN u + uᵀR u dt`` for ``ẋ = A x + B u``; the control is
``u = -K x`` with ``K = R⁻¹(BᵀP + Nᵀ)`` and ``P`` the stabilizing solution of the
algebraic Riccati equation (10) written with the cross term (docs/physics.md §1):

    AᵀP + PA − (PB + N) R⁻¹ (BᵀP + Nᵀ) + Q = 0.
"""
from typing import NamedTuple

import numpy as np
import scipy.linalg


class LqrError(ValueError):
    """The LQR problem has no stabilizing solution (unstabilizable pair, failed solve)."""


class LqrResult(NamedTuple):
    """Result of :func:`lqr`.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        State-feedback gain, ``u = -K x`` (input units per state unit).
    P : ndarray, shape (n, n)
        Stabilizing solution of the Riccati equation (10).
    poles : ndarray, shape (n,)
        Eigenvalues of ``A - B K``, 1/s.
    """

    K: np.ndarray
    P: np.ndarray
    poles: np.ndarray


def _as_matrices(A, B, Q, R, N):
    A, B, Q, R = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Q, R))
    n, m = B.shape
    N = np.zeros((n, m)) if N is None else np.asarray(N, dtype=float).reshape(n, m)
    for name, M, shape in (("A", A, (n, n)), ("Q", Q, (n, n)), ("R", R, (m, m))):
        if M.shape != shape:
            raise LqrError(f"lqr: {name} has shape {M.shape}, expected {shape}")
    return A, B, Q, R, N


def unstabilizable_modes(A, B, tol=1e-9):
    """Eigenvalues of ``A`` with ``Re ≥ 0`` that ``B`` cannot move (PBH test).

    A mode λ is uncontrollable when ``[A − λI, B]`` loses rank; only those in the closed
    right half-plane make the pair unstabilizable.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    tol : float
        Rank tolerance relative to the largest singular value, and the margin on Re λ.

    Returns
    -------
    list of complex
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n = A.shape[0]
    bad = []
    scale = max(np.linalg.norm(A, 2), 1.0)
    for lam in np.linalg.eigvals(A):
        if lam.real < -tol * scale:
            continue
        sv = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        if sv[-1] <= tol * sv[0]:
            bad.append(complex(lam))
    return bad


def lqr(A, B, Q, R, N=None):
    """Continuous-time LQR with cross term, eqs (9)-(11).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like, shape (n, n)
        State weight, symmetric positive semidefinite.
    R : array_like, shape (m, m)
        Input weight, symmetric positive definite.
    N : array_like, shape (n, m), optional
        Cross weight (``2xᵀN u`` in the index); zero if omitted.

    Returns
    -------
    LqrResult
        ``(K, P, poles)`` with ``u = -K x``.

    Raises
    ------
    LqrError
        If ``(A, B)`` is not stabilizable, the Riccati solve fails, or the solution
        does not stabilize the closed loop.

    Examples
    --------
    >>> res = lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), [[1.0]])
    >>> np.round(res.K, 6)
    array([[1.      , 1.732051]])
    """
    A, B, Q, R, N = _as_matrices(A, B, Q, R, N)
    bad = unstabilizable_modes(A, B)
    if bad:
        raise LqrError(f"lqr: (A, B) is not stabilizable, uncontrollable mode(s) {bad}")
    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise LqrError(f"lqr: Riccati solve failed ({exc})") from None
    P = 0.5 * (P + P.T)
    K = np.linalg.solve(R, B.T @ P + N.T)
    poles = np.linalg.eigvals(A - B @ K)
    if not np.all(np.isfinite(poles)) or np.max(poles.real) >= 0.0:
        raise LqrError(f"lqr: solution does not stabilize, max Re(pole) = "
                       f"{np.max(poles.real):.3g} 1/s")
    return LqrResult(K, P, poles)


def riccati_residual(A, B, Q, R, N, P):
    """Relative residual of the Riccati equation (10) with cross term.

    Parameters
    ----------
    A, B, Q, R : array_like
        As for :func:`lqr`.
    N : array_like or None
        Cross weight, zero if None.
    P : array_like, shape (n, n)
        Candidate solution.

    Returns
    -------
    float
        ``‖AᵀP + PA − (PB+N)R⁻¹(BᵀP+Nᵀ) + Q‖_F`` divided by the sum of the Frobenius
        norms of those four terms (0 for an exact solution, dimensionless).
    """
    A, B, Q, R, N = _as_matrices(A, B, Q, R, N)
    P = np.asarray(P, dtype=float)
    G = P @ B + N
    terms = (A.T @ P, P @ A, -G @ np.linalg.solve(R, G.T), Q)
    scale = sum(np.linalg.norm(T) for T in terms)
    return float(np.linalg.norm(sum(terms)) / scale) if scale > 0 else 0.0


#: Samples per period of the fastest closed-loop mode for a sampled (emulated)
#: continuous design (Franklin, Powell & Workman, Digital Control of Dynamic Systems,
#: §7.1: 20 or more keeps the sampled loop close to the continuous one).
SAMPLES_PER_PERIOD = 20.0


def emulation_step(poles, samples=SAMPLES_PER_PERIOD):
    """Largest step at which a continuous-time design sampled with a held force holds, s.

    The LQR gain is designed in continuous time; across an FMU boundary it is applied
    at the communication points and its force held over each step, which adds about
    half a step of delay. The design holds while the step is small against the fastest
    closed-loop mode: ``h <= 1 / (samples · f_max)``, ``f_max = max |pole| / 2π``.

    Parameters
    ----------
    poles : array_like
        Closed-loop poles, 1/s (``LqrResult.poles``).
    samples : float
        Samples per period of the fastest mode.

    Examples
    --------
    >>> round(emulation_step([-1.0 + 2 * np.pi * 10j]), 6)     # a 10 Hz mode
    0.004999
    """
    f_max = float(np.max(np.abs(np.asarray(poles)))) / (2.0 * np.pi)
    return 1.0 / (samples * f_max)
