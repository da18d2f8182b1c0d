"""Frequency responses of Figs 3-4: a periodic multisine road and its exact-bin estimator.

The road is a sum of sines on the grid ``f_k = k / T`` of one period ``T``; after the
transients have died out every signal of a linear system is periodic with ``T``, so the
DFT of one whole period gives the response at each excited bin exactly, with no leakage
and no window (``H(f_k) = Y_k / U_k``). The state-space curves drawn over the measured
points come from models/ (eqs 1-3 and the LQR of eqs 9-11).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models import quarter_car as qc
from models.lqr import lqr


@dataclass(frozen=True)
class Multisine:
    """A road multisine ``z_r(t) = w(t) Σ a sin(2π f_k t + φ_k)``.

    Attributes
    ----------
    period : float
        Period T, s; the frequency grid is 1/T.
    bins : tuple of int
        Excited DFT bins k (frequencies k/T, Hz).
    amplitude : float
        Amplitude of each sine, m.
    fade : float
        Length of the raised-cosine fade-in w(t), s (so that the road starts at rest).
    settle : float
        Time after the fade-in before the analysed period starts, s.
    """

    period: float
    bins: tuple
    amplitude: float = 0.5e-3
    fade: float = 1.0
    settle: float = 3.0

    @property
    def freqs(self):
        """Excited frequencies, Hz."""
        return np.asarray(self.bins, dtype=float) / self.period

    @property
    def duration(self):
        """Simulated time needed: fade-in, settling and one whole period, s."""
        return self.fade + self.settle + self.period

    def phases(self):
        """Schroeder phases ``-π k (k-1) / n``, rad: a low crest factor for a flat spectrum."""
        k = np.arange(1, len(self.bins) + 1)
        return -np.pi * k * (k - 1) / len(self.bins)

    def road(self, t):
        """Road height and rate at times `t`.

        Parameters
        ----------
        t : array_like
            Time, s.

        Returns
        -------
        z_r, v_r : ndarray
            Height (m) and its exact time derivative (m/s), fade-in included.
        """
        t = np.asarray(t, dtype=float)
        w = 2 * np.pi * self.freqs[:, None]
        arg = w * t[None, :] + self.phases()[:, None]
        s = self.amplitude * np.sin(arg).sum(axis=0)
        ds = self.amplitude * (w * np.cos(arg)).sum(axis=0)
        x = np.clip(t / self.fade, 0.0, 1.0)
        fade = 0.5 * (1 - np.cos(np.pi * x))
        dfade = np.where((t > 0) & (t < self.fade),
                         0.5 * np.pi / self.fade * np.sin(np.pi * x), 0.0)
        return fade * s, fade * ds + dfade * s


def log_bins(period, f_lo, f_hi, n, extra_freqs=()):
    """Roughly log-spaced integer bins between `f_lo` and `f_hi`, Hz, plus `extra_freqs`.

    Parameters
    ----------
    period : float
        Multisine period, s.
    f_lo, f_hi : float
        Band, Hz (f_lo >= 1/period).
    n : int
        Number of log-spaced points before rounding to bins (duplicates removed).
    extra_freqs : sequence of float
        Frequencies that must be excited (rounded to the nearest bin), Hz, e.g. the
        resonances where the report compares model and measurement.

    Returns
    -------
    tuple of int
    """
    k = np.rint(np.geomspace(f_lo * period, f_hi * period, n)).astype(int)
    k = np.concatenate([k, np.rint(np.asarray(extra_freqs) * period).astype(int)])
    return tuple(int(b) for b in np.unique(k[k >= 1]))


def frf_bins(u, y, fs, period, bins):
    """Transfer function at the excited bins from the last whole period of `u` and `y`.

    Parameters
    ----------
    u, y : array_like
        Input and output, sampled at `fs` from t = 0, in steady state over the last
        period (the record must hold at least one period).
    fs : float
        Sampling frequency, Hz.
    period : float
        Period of the excitation, s; ``period * fs`` must be an integer.
    bins : sequence of int
        DFT bins of one period to evaluate.

    Returns
    -------
    ndarray of complex
        ``Y_k / U_k`` (unit of y per unit of u).
    """
    n = int(round(period * fs))
    if abs(n - period * fs) > 1e-6 * n:
        raise ValueError(f"freqresp: period {period} s is not a whole number of samples at {fs} Hz")
    u, y = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
    if u.size < n or y.size != u.size:
        raise ValueError(f"freqresp: need one period ({n} samples) of u and y, got {u.size}, {y.size}")
    U, Y = np.fft.rfft(u[-n:]), np.fft.rfft(y[-n:])
    b = np.asarray(bins, dtype=int)
    return Y[b] / U[b]


def model_frf(f, controlled, p=None):
    """State-space responses of the quarter car to road displacement, eqs (1)-(3), (9).

    The road velocity is the disturbance of the paper's model, so a response to road
    displacement is ``jω`` times the one to road velocity.

    Parameters
    ----------
    f : array_like
        Frequencies, Hz.
    controlled : bool
        True: LQR state feedback ``Fa = -K x`` with Table I weights (ideal actuator);
        False: passive.
    p : QuarterCarParams, optional
        Default: the project's quarter car.

    Returns
    -------
    dict
        ``"a_s"``: sprung-mass acceleration per road height, (m/s²)/m;
        ``"defl_tyre"``: tyre deflection ``zu - zr`` per road height, m/m.
    """
    p = p or qc.QuarterCarParams()
    A, B, L = qc.paper_state_space(p)
    C1, D1 = qc.sprung_acceleration_output(p)
    if controlled:
        Q, N, R = qc.lqr_weights(p)
        K = lqr(A, B, Q, R, N).K
        A, C1 = A - B @ K, C1 - D1 @ K
    C = np.vstack([C1, [[0.0, 0.0, 1.0, 0.0]]])
    s = 2j * np.pi * np.asarray(f, dtype=float)
    n = A.shape[0]
    H = np.array([C @ np.linalg.solve(si * np.eye(n) - A, L)[:, 0] * si for si in s])
    return {"a_s": H[:, 0], "defl_tyre": H[:, 1]}


def resonances(p=None):
    """Body mode and wheel hop of the passive quarter car, Hz (peaks of |a_s / z_r|).

    Returns
    -------
    (float, float)
        Frequencies of the largest peak of ``|a_s/z_r|`` below and above 5 Hz.
    """
    f = np.geomspace(0.5, 30.0, 4000)
    mag = np.abs(model_frf(f, controlled=False, p=p)["a_s"])
    lo, hi = f < 5.0, f >= 5.0
    return float(f[lo][np.argmax(mag[lo])]), float(f[hi][np.argmax(mag[hi])])
