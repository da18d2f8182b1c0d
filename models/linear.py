"""Exact zero-order-hold stepping of linear units (docs/physics.md §1, last paragraph).

A linear co-simulation unit holds its inputs over a communication step, so the step is
integrated exactly by the matrix exponential of the augmented system. ``expm`` runs once
per step size; afterwards a step is two small matrix-vector products.
"""
import copy
import math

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


def affine_function(rows, n_x, n_u):
    """Compile ``y_i = Σ_j rows[i][j]·(x ++ u)_j`` into a function ``f(x, u) -> list``.

    The per-step work of a linear unit is a handful of products of known constants with
    a few state and input values. Python runs that fastest as one straight-line
    expression per output with the constants as literals (``repr`` of a float is exact),
    so the expression is written once here and compiled: about a third of the time of
    a loop over the rows, with the same products added in the same order from 0.0
    (zero coefficients are left out, which changes no finite sum).

    Parameters
    ----------
    rows : sequence of sequences of float
        One row per output, of length ``n_x + n_u``.
    n_x, n_u : int
        How many of the arguments are states (``x``) and inputs (``u``).
    """
    names = [f"x{j}" for j in range(n_x)] + [f"u{k}" for k in range(n_u)]
    exprs = []
    for row in rows:
        # from 0.0, as a sum does: a first product of -0.0 gives +0.0
        terms = ["0.0"] + [f"{float(c)!r} * {names[j]}" for j, c in enumerate(row)
                           if c != 0.0]
        exprs.append(" + ".join(terms))
    unpack = "".join(f"    {', '.join(part)}, = {var}\n"
                     for part, var in ((names[:n_x], "x"), (names[n_x:], "u")) if part)
    source = f"def f(x, u):\n{unpack}    return [{', '.join(exprs)}]\n"
    scope = {"inf": math.inf, "nan": math.nan}   # what repr writes for them
    exec(compile(source, "<models.linear.affine_function>", "exec"), scope)
    return scope["f"]


class LinearUnit:
    """A linear system ``ẋ = A x + B u``, ``y = C x + D u`` stepped exactly.

    The per-step work is done on plain Python floats (:meth:`step_values`,
    :meth:`output_values`) by functions compiled from the matrices
    (:func:`affine_function`): for the project's units (4 states, 2-3 inputs, 8
    outputs) a fifth of numpy's small matrix products and the array conversions around
    them. The state is a plain list, so ``copy.deepcopy`` saves and restores it whole;
    the compiled functions are made again after a copy or unpickling.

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
        self._all = tuple(range(self.C.shape[0]))
        self._cache = {}      # h -> rows of [Ad Bd] (floats): picklable, kept in copies
        self._compiled = {}   # what affine_function made: remade, never copied

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_compiled"] = {}
        return state

    def __deepcopy__(self, memo):
        new = self.__class__.__new__(self.__class__)
        memo[id(self)] = new
        new.__dict__.update(copy.deepcopy(self.__getstate__(), memo))
        return new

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
                self._compiled.clear()
            Ad, Bd = zoh(self.A, self.B, h)
            # row i of [Ad Bd], to multiply with [x u] in one pass
            rows = tuple(tuple(float(a) for a in r) for r in np.hstack([Ad, Bd]))
            self._cache[h] = rows
            return rows

    def _function(self, key):
        """The compiled map of ``key``: a step size, or a tuple of output indices."""
        try:
            return self._compiled[key]
        except KeyError:
            n, m = self.B.shape
            if isinstance(key, tuple):
                rows = np.hstack([self.C, self.D])[list(key)]
            else:
                rows = self._discrete(key)
            f = self._compiled[key] = affine_function(rows, n, m)
            return f

    def step_values(self, u, h):
        """Advance the state by ``h`` s with the input ``u`` (floats, length m) held."""
        try:
            f = self._compiled[h]
        except KeyError:
            f = self._function(h)
        self._x = f(self._x, u)

    def output_values(self, u, which=None):
        """Outputs ``y = C x + D u`` at the current state, as a list of floats.

        ``which``: a tuple of output indices to compute only those (in that order).
        """
        key = self._all if which is None else which
        try:
            f = self._compiled[key]
        except KeyError:
            f = self._function(key)
        return f(self._x, u)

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
