"""Exact zero-order-hold stepping of linear units (docs/physics.md §1, last paragraph).

A linear co-simulation unit holds its inputs over a communication step, so the step is
integrated exactly by the matrix exponential of the augmented system. ``expm`` runs once
per step size; afterwards a step is two small matrix-vector products.
"""
import numpy as np
import scipy.linalg

_CACHE_MAX = 8  # a master uses one or two step sizes; bound the cache anyway


def zoh(A, B, h):
    """Exact discretisation with the input held over the step.

    ``x(t+h) = Ad x(t) + Bd u`` with ``Ad = e^{Ah}``, ``Bd = ∫₀ʰ e^{Aτ} dτ B``, both read
    from ``expm([[A, B], [0, 0]] h)`` (valid also for singular ``A``).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    h : float
        Step, s (> 0).

    Returns
    -------
    Ad : ndarray, shape (n, n)
    Bd : ndarray, shape (n, m)
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    if not h > 0.0:
        raise ValueError(f"zoh: step h must be > 0 s, got {h!r}")
    m = B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * h)
    return E[:n, :n].copy(), E[:n, n:].copy()


class LinearUnit:
    """A linear system ``ẋ = A x + B u``, ``y = C x + D u`` stepped exactly.

    State is in plain attributes (numpy arrays and a dict), so ``copy.deepcopy`` saves
    and restores it whole.

    Parameters
    ----------
    A, B, C, D : array_like
        Continuous-time matrices, shapes (n, n), (n, m), (p, n), (p, m).
    x0 : array_like, shape (n,), optional
        Initial state, zero if omitted.

    Attributes
    ----------
    x : ndarray, shape (n,)
        Current state.
    """

    def __init__(self, A, B, C, D, x0=None):
        self.A = np.atleast_2d(np.asarray(A, dtype=float))
        n = self.A.shape[0]
        self.B = np.asarray(B, dtype=float).reshape(n, -1)
        self.C = np.asarray(C, dtype=float).reshape(-1, n)
        self.D = np.asarray(D, dtype=float).reshape(self.C.shape[0], self.B.shape[1])
        self.x = np.zeros(n) if x0 is None else np.array(x0, dtype=float).reshape(n)
        self._cache = {}

    def step(self, u, h):
        """Advance the state by ``h`` seconds with the input ``u`` held.

        Parameters
        ----------
        u : array_like, shape (m,)
            Input, held constant over the step.
        h : float
            Step, s.

        Returns
        -------
        ndarray
            The new state (also stored in ``x``).
        """
        try:
            Ad, Bd = self._cache[h]
        except KeyError:
            if len(self._cache) >= _CACHE_MAX:
                self._cache.clear()
            Ad, Bd = self._cache[h] = zoh(self.A, self.B, h)
        self.x = Ad @ self.x + Bd @ np.asarray(u, dtype=float)
        return self.x

    def output(self, u):
        """Outputs ``y = C x + D u`` at the current state.

        Parameters
        ----------
        u : array_like, shape (m,)
            Current input (matters where ``D`` is nonzero).

        Returns
        -------
        ndarray, shape (p,)
        """
        return self.C @ self.x + self.D @ np.asarray(u, dtype=float)
