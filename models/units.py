"""Physical constants and unit conversions used across the models.

One concept, one place: every other module takes its constants from here, so the
paper's Table II reading (kgf/mm, docs/physics.md §3) is decided in a single spot.
It also holds the one check every parameter dataclass makes first: :func:`require_finite`.
"""
import dataclasses
import math
import numbers

import numpy as np

#: Standard gravity as used by the kilogram-force, N per kgf (exact by definition).
KGF = 9.80665

#: Atmospheric pressure of the paper's Table III, Pa (absolute).
P_ATM = 101356.0

#: Gravitational acceleration of the paper's Table II, m/s².
G = 9.81

#: Reference state of "free air", in which compressors are rated: 1.013 bar, 20 °C.
FREE_AIR_P, FREE_AIR_T = 101300.0, 293.15

#: Gas constant of air, J/(kg·K) (Table III).
R_AIR = 287.0


def free_air_l_per_min(m_dot):
    """A mass flow of air as the volume flow of free air (1.013 bar, 20 °C), L/min.

    Parameters
    ----------
    m_dot : float or array_like
        Mass flow, kg/s.

    Examples
    --------
    >>> round(free_air_l_per_min(0.008))     # the default compressor, 8 g/s
    399
    """
    return m_dot * (R_AIR * FREE_AIR_T / FREE_AIR_P) * 60e3


def kgf_per_mm(x):
    """Convert a spring rate from kgf/mm to N/m.

    The paper's Table II prints "kgf/m", but only kgf/mm gives a vehicle that is
    statically stable in roll (docs/physics.md §3), so rates are read as kgf/mm.

    Parameters
    ----------
    x : float or array_like
        Spring rate, kgf/mm.

    Returns
    -------
    float or ndarray
        Spring rate, N/m (``x * 9806.65``).

    Examples
    --------
    >>> round(kgf_per_mm(42.0))
    411879
    """
    return x * KGF * 1000.0


def require_finite(params):
    """Raise a one-line ValueError naming the first number field of ``params`` that is
    not finite (NaN, +inf or -inf).

    Every parameter dataclass of ``models`` calls this first in ``__post_init__``, so a
    value like ``1e400`` (read as inf) is refused as NaN is, before the range checks
    (which ``inf > 0`` would pass). No field takes infinity as a meaning: where one
    might (a pulse that never ends, a compressor that never cuts out, a tyre that never
    lifts off) another kind or a large finite value says it without inf's arithmetic
    (``inf * 0`` is NaN).

    Parameters
    ----------
    params : dataclass instance
        Its ``int``/``float`` fields are checked; strings and booleans pass.

    Examples
    --------
    >>> from models.tyre import TyreParams
    >>> TyreParams(kt=float("inf"))
    Traceback (most recent call last):
    ...
    ValueError: TyreParams.kt must be finite, got inf
    """
    for f in dataclasses.fields(params):
        v = getattr(params, f.name)
        if isinstance(v, numbers.Real):
            check_finite(f"{type(params).__name__}.{f.name}", v)


def check_finite(name, value):
    """Raise ``ValueError("<name> must be finite, got <value>")`` for NaN or ±inf.

    The one message of :func:`require_finite`, for values that are not dataclass fields
    (the LQR weights ``rho``).
    """
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {float(value)!r}")


def finite_weights(rho, n, what):
    """``rho`` as a float array of ``n`` finite weights, or a one-line ``ValueError``
    (``"<what> rho needs n weights"``, ``"<what> rho2 must be finite"``)."""
    rho = np.asarray(rho, dtype=float)
    if rho.shape != (n,):
        raise ValueError(f"{what} rho needs {n} weights, got {rho.size}")
    for i, w in enumerate(rho):
        check_finite(f"{what} rho{i + 1}", w)
    return rho
