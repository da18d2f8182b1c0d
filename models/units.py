"""Physical constants and unit conversions used across the models.

One concept, one place: every other module takes its constants from here, so the
paper's Table II reading (kgf/mm, docs/physics.md §3) is decided in a single spot.
"""

#: Standard gravity as used by the kilogram-force, N per kgf (exact by definition).
KGF = 9.80665

#: Atmospheric pressure of the paper's Table III, Pa (absolute).
P_ATM = 101356.0

#: Gravitational acceleration of the paper's Table II, m/s².
G = 9.81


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
