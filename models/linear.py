"""Exact zero-order-hold stepping of linear units (docs/physics.md §1, last paragraph).

A linear co-simulation unit holds its inputs over a communication step, so the step is
integrated exactly by the matrix exponential of the augmented system. ``expm`` runs once
per step size; afterwards a step is two small matrix-vector products.
"""
from operator import mul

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

    The per-step work is done on plain Python floats (:meth:`step_values`,
    :meth:`output_values`): for the project's units (4 states, 2-3 inputs, 8 outputs)
    that is about half the cost of numpy's small matrix products and of the array
    conversions around them, and ``C``, ``D`` are mostly zeros, which the float path
    skips. State is in plain attributes (a list and dicts), so ``copy.deepcopy`` saves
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
        Current state (a copy; assigning it sets the state).
    """

    def __init__(self, A, B, C, D, x0=None):
        self.A = np.atleast_2d(np.asarray(A, dtype=float))
        n = self.A.shape[0]
        self.B = np.asarray(B, dtype=float).reshape(n, -1)
        self.C = np.asarray(C, dtype=float).reshape(-1, n)
        self.D = np.asarray(D, dtype=float).reshape(self.C.shape[0], self.B.shape[1])
        self.x = np.zeros(n) if x0 is None else np.array(x0, dtype=float).reshape(n)
        # y_i = sum of c·x_j over the nonzero C entries + sum of d·u_k over D's
        self._rows = tuple((tuple((j, float(c)) for j, c in enumerate(cr) if c != 0.0),
                            tuple((k, float(d)) for k, d in enumerate(dr) if d != 0.0))
                           for cr, dr in zip(self.C, self.D))
        self._cache = {}

    @property
    def x(self):
        return np.array(self._x)

    @x.setter
    def x(self, value):
        self._x = [float(v) for v in np.asarray(value, dtype=float).reshape(-1)]

    def _discrete(self, h):
        """The rows of ``[Ad Bd]`` of step h as tuples of floats (expm once per h)."""
        try:
            return self._cache[h]
        except KeyError:
            if len(self._cache) >= _CACHE_MAX:
                self._cache.clear()
            Ad, Bd = zoh(self.A, self.B, h)
            # row i of [Ad Bd], to multiply with [x u] in one pass
            rows = tuple(tuple(float(a) for a in r) for r in np.hstack([Ad, Bd]))
            self._cache[h] = rows
            return rows

    def step_values(self, u, h):
        """Advance the state by ``h`` s with the input ``u`` (floats, length m) held."""
        xu = self._x + list(u)
        # map(mul, ...) runs in C: no Python frame per product, unlike a generator
        self._x = [sum(map(mul, r, xu)) for r in self._discrete(h)]

    def output_values(self, u):
        """Outputs ``y = C x + D u`` at the current state, as a list of floats."""
        x, y = self._x, []
        for cr, dr in self._rows:
            acc = 0.0
            for j, c in cr:
                acc += c * x[j]
            for k, d in dr:
                acc += d * u[k]
            y.append(acc)
        return y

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
        self.step_values([float(v) for v in np.asarray(u, dtype=float).reshape(-1)], h)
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
        return np.array(self.output_values(
            [float(v) for v in np.asarray(u, dtype=float).reshape(-1)]))
