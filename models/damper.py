"""Hydraulic suspension damper with a digressive, asymmetric characteristic.

A truck's telescopic damper is stiffer in rebound (extension) than in compression, so
that a bump is let through softly and the rebound of the spring is held, and its valves
open at a knee velocity (blow-off), above which the force rises more slowly:
bilinear on each side, continuous at zero and at both knees. The paper's suspension
is linear (``bs`` of eq 1); this unit stands for the real one, between the masses,
with the quarter car's ``bs`` set to 0 (docs/physics.md, the nonlinear damper).

Signs: the relative velocity ``v = żs − żu`` (the quarter car's ``defl_rate``) is
positive in extension (rebound). :func:`damper_force` is the force resisting that
motion, ``f(v)``, of the sign of ``v``; on the masses it acts as ``−f(v)`` in the
convention of docs/interfaces.md (positive pushing them apart), the ``F_act`` it
replaces.
"""
from dataclasses import dataclass

from .units import require_finite


@dataclass(frozen=True)
class DamperParams:
    """Damper parameters (defaults: a heavy truck's rear damper per wheel).

    The low-speed slopes average the linear ``bs`` of the quarter car
    (2·0.35·√(ks·Ms) ≈ 21.6 kN·s/m), rebound three times compression; the valves open
    at 0.2 m/s, beyond which each slope is 35 % of its low-speed value.

    Attributes
    ----------
    c_rebound : float
        Slope in rebound (extension, ``v > 0``) below the knee, N·s/m.
    c_compression : float
        Slope in compression (``v < 0``) below the knee, N·s/m.
    v_knee_rebound : float
        Rebound velocity at which the blow-off valve opens, m/s (> 0).
    v_knee_compression : float
        Compression speed at which its valve opens, m/s (> 0, a magnitude).
    c_rebound_blowoff : float
        Slope in rebound above the knee, N·s/m.
    c_compression_blowoff : float
        Slope in compression above the knee, N·s/m.
    """

    c_rebound: float = 32.4e3
    c_compression: float = 10.8e3
    v_knee_rebound: float = 0.2
    v_knee_compression: float = 0.2
    c_rebound_blowoff: float = 11.34e3
    c_compression_blowoff: float = 3.78e3

    def __post_init__(self):
        require_finite(self)
        for name in ("c_rebound", "c_compression", "c_rebound_blowoff",
                     "c_compression_blowoff"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"DamperParams.{name} must be >= 0, "
                                 f"got {getattr(self, name)!r}")
        for name in ("v_knee_rebound", "v_knee_compression"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"DamperParams.{name} must be > 0, "
                                 f"got {getattr(self, name)!r}")


def damper_force(p, v):
    """Force the damper sets against the relative velocity ``v``.

    Bilinear on each side of zero::

        f(v) = c_r v                          0 <= v <= v_r
             = c_r v_r + c_rb (v - v_r)       v > v_r
             = c_c v                          -v_c <= v < 0
             = -c_c v_c + c_cb (v + v_c)      v < -v_c

    with ``c_r, c_c`` the low-speed slopes, ``c_rb, c_cb`` those with the valve open,
    ``v_r, v_c`` the knees. ``f`` is continuous, of the sign of ``v`` and non-decreasing,
    so ``f(v) v >= 0``: the damper only dissipates.

    Parameters
    ----------
    p : DamperParams
    v : float
        Relative velocity ``żs − żu``, m/s, positive in extension (rebound).

    Returns
    -------
    float
        ``f(v)``, N; the force on the masses, positive pushing them apart, is ``-f(v)``.

    Examples
    --------
    >>> p = DamperParams()
    >>> damper_force(p, 0.1)           # below the knee: 32.4 kN·s/m × 0.1 m/s
    3240.0
    >>> round(damper_force(p, 0.5), 6) # knee force 6480 N, then 11.34 kN·s/m × 0.3 m/s
    9882.0
    """
    if v >= 0.0:
        c, knee, c_open = p.c_rebound, p.v_knee_rebound, p.c_rebound_blowoff
        return float(c * v if v <= knee else c * knee + c_open * (v - knee))
    c, knee, c_open = p.c_compression, p.v_knee_compression, p.c_compression_blowoff
    return float(c * v if v >= -knee else -c * knee + c_open * (v + knee))
