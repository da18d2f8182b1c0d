"""Point-contact tyre with lift-off, the ``kt (zu - zr)`` term of eq (2) as a unit.

The tyre is its own co-simulation unit (docs/physics.md §1), so that a nonlinear tyre or one
from another tool can replace it. Force conventions are those of docs/interfaces.md.
"""
from dataclasses import dataclass

from .units import G, kgf_per_mm, require_finite


@dataclass(frozen=True)
class TyreParams:
    """Tyre parameters.

    Attributes
    ----------
    kt : float
        Radial stiffness, N/m (112 kgf/mm, Table II read as kgf/mm).
    ct : float
        Radial damping, N·s/m (the paper has none).
    F_static : float
        Static wheel load carried at equilibrium, N (quarter-car sprung plus unsprung
        weight, (2305 + 325)·9.81).
    """

    kt: float = kgf_per_mm(112.0)
    ct: float = 0.0
    F_static: float = (2305.0 + 325.0) * G

    def __post_init__(self):
        require_finite(self)
        if not self.kt > 0.0:
            raise ValueError(f"TyreParams.kt must be > 0, got {self.kt!r}")
        if not self.ct >= 0.0:
            raise ValueError(f"TyreParams.ct must be >= 0, got {self.ct!r}")
        if not self.F_static >= 0.0:
            raise ValueError(f"TyreParams.F_static must be >= 0, got {self.F_static!r}")


def tyre_force(p, z_u, v_u, z_r, v_r):
    """Dynamic vertical force of the road on the wheel, with lift-off.

    In contact ``F = kt (z_r − z_u) + ct (v_r − v_u)`` (eq 2's tyre term, positive up).
    The tyre cannot pull: when the total load ``F_static + F`` would be negative the
    wheel is off the ground and ``F = −F_static`` (total load zero).

    Parameters
    ----------
    p : TyreParams
    z_u, v_u : float
        Wheel position (m, up from equilibrium) and velocity (m/s).
    z_r, v_r : float
        Road height (m) and its rate (m/s) under the wheel.

    Returns
    -------
    F_tyre : float
        Dynamic tyre force, N.
    contact : bool
        False while lifted off.
    """
    F = p.kt * (z_r - z_u) + p.ct * (v_r - v_u)
    if p.F_static + F < 0.0:
        return -float(p.F_static), False
    return float(F), True
