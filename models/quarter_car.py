"""Quarter-car model of the paper, eqs (1)-(4) and (9)-(11).

Two forms of the same 2-DOF system (docs/physics.md §1):

- :func:`paper_state_space`, the paper's state ``x = [zs - zu, żs, zu - zr, żu]`` with
  the actuator force ``Fa`` as input and the road *velocity* ``żr`` as disturbance;
  the LQR is designed on this form.
- :func:`split_state_space`, absolute deviations ``x = [zs, vs, zu, vu]`` driven by the
  tyre force and the actuator force, for co-simulation where the tyre is its own unit.

Signs follow docs/interfaces.md: positions up, ``Fa`` (``F_act``) pushes the masses apart,
``F_tyre`` is the road's force on the wheel, positive up.
"""
from dataclasses import dataclass
import math

import numpy as np

from .units import finite_weights, kgf_per_mm, require_finite

#: Table I weights (ρ1..ρ4) of index (4), on (zs-zu)², żs², (zu-zr)², żu².
RHO_QUARTER = (1e4, 100.0, 1.5e5, 100.0)

#: Output names of :func:`split_state_space`, in row order (docs/interfaces.md, QuarterCar).
SPLIT_OUTPUTS = ("z_s", "v_s", "a_s", "z_u", "v_u", "a_u", "defl", "defl_rate")

_MS, _KS = 4610.0 / 2.0, kgf_per_mm(42.0)
_ZETA = 0.35


@dataclass(frozen=True)
class QuarterCarParams:
    """Quarter-car parameters: one side of the paper's axle (docs/physics.md §1, §3).

    Attributes
    ----------
    Ms : float
        Sprung mass, kg (4610/2).
    Mu : float
        Unsprung mass, kg (650/2).
    ks : float
        Suspension stiffness, N/m (42 kgf/mm, Table II read as kgf/mm).
    kt : float
        Tyre stiffness, N/m (112 kgf/mm).
    bs : float
        Suspension damping, N·s/m; default ``2·0.35·√(ks·Ms)`` for the default ks, Ms
        (it does not follow a changed ks or Ms: every field is an independent
        parameter, as in the FMU).
    """

    Ms: float = _MS
    Mu: float = 650.0 / 2.0
    ks: float = _KS
    kt: float = kgf_per_mm(112.0)
    bs: float = 2.0 * _ZETA * math.sqrt(_KS * _MS)

    def __post_init__(self):
        require_finite(self)
        for name in ("Ms", "Mu", "ks", "kt"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"QuarterCarParams.{name} must be > 0, "
                                 f"got {getattr(self, name)!r}")
        if not self.bs >= 0.0:
            raise ValueError(f"QuarterCarParams.bs must be >= 0, got {self.bs!r}")


def paper_state_space(p):
    """State space of eqs (1)-(3): ``ẋ = A x + B Fa + L żr``.

    Parameters
    ----------
    p : QuarterCarParams

    Returns
    -------
    A : ndarray, shape (4, 4)
        For ``x = [zs - zu (m), żs (m/s), zu - zr (m), żu (m/s)]``.
    B : ndarray, shape (4, 1)
        Input matrix of the actuator force ``Fa``, N (pushes the masses apart).
    L : ndarray, shape (4, 1)
        Disturbance matrix of the road velocity ``żr``, m/s: ``[0, 0, -1, 0]ᵀ``.
    """
    Ms, Mu, ks, kt, bs = p.Ms, p.Mu, p.ks, p.kt, p.bs
    A = np.array([
        [0.0, 1.0, 0.0, -1.0],
        [-ks / Ms, -bs / Ms, 0.0, bs / Ms],
        [0.0, 0.0, 0.0, 1.0],
        [ks / Mu, bs / Mu, -kt / Mu, -bs / Mu],
    ])
    B = np.array([[0.0], [1.0 / Ms], [0.0], [-1.0 / Mu]])
    L = np.array([[0.0], [0.0], [-1.0], [0.0]])
    return A, B, L


def sprung_acceleration_output(p):
    """Sprung-mass acceleration as an output, ``z̈s = C1 x + D1 Fa`` (eq 1).

    Parameters
    ----------
    p : QuarterCarParams

    Returns
    -------
    C1 : ndarray, shape (1, 4)
        On the state of :func:`paper_state_space`, m/s² per state unit.
    D1 : ndarray, shape (1, 1)
        Direct feedthrough of ``Fa``, ``1/Ms`` (m/s² per N).
    """
    A, B, _ = paper_state_space(p)
    return A[1:2, :].copy(), B[1:2, :].copy()


def lqr_weights(p, rho=RHO_QUARTER):
    """Weights of index (4) as ``J = ∫ xᵀQx + 2xᵀN Fa + Faᵀ R Fa dt``.

    Because ``z̈s`` depends on ``Fa``, squaring it gives the cross term:
    ``Q = C1ᵀC1 + diag(ρ)``, ``N = C1ᵀD1``, ``R = D1ᵀD1`` (docs/physics.md §1).

    Parameters
    ----------
    p : QuarterCarParams
    rho : sequence of 4 float
        ρ1..ρ4 of eq (4), default Table I.

    Returns
    -------
    Q : ndarray, shape (4, 4)
    N : ndarray, shape (4, 1)
    R : ndarray, shape (1, 1)
        In SI units of the state and of ``Fa`` (N).
    """
    rho = finite_weights(rho, 4, "quarter-car")
    C1, D1 = sprung_acceleration_output(p)
    return C1.T @ C1 + np.diag(rho), C1.T @ D1, D1.T @ D1


def split_state_space(p):
    """Quarter car in absolute deviations, driven by the tyre and actuator forces.

    Eqs (1)-(2) with ``kt (zu - zr)`` replaced by the input ``-F_tyre``, so that the
    tyre can be a separate co-simulation unit. Closing it with
    ``F_tyre = kt (zr - zu)`` gives back the dynamics of :func:`paper_state_space`.

    Parameters
    ----------
    p : QuarterCarParams

    Returns
    -------
    A : ndarray, shape (4, 4)
        For ``x = [zs (m), vs (m/s), zu (m), vu (m/s)]``.
    B : ndarray, shape (4, 2)
        For ``u = [F_tyre (N, road on wheel, up), F_act (N, pushes masses apart)]``.
    C : ndarray, shape (8, 4)
    D : ndarray, shape (8, 2)
        For ``y = SPLIT_OUTPUTS`` (m, m/s, m/s²). The accelerations have direct
        feedthrough: ``a_s`` from ``F_act`` only (the tyre force acts on the wheel),
        ``a_u`` from both forces (rows 2 and 5 of ``D``), so a co-simulation master must
        treat those input → output pairs as algebraic dependencies; all other outputs
        depend on the state only.
    """
    Ms, Mu, ks, bs = p.Ms, p.Mu, p.ks, p.bs
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-ks / Ms, -bs / Ms, ks / Ms, bs / Ms],
        [0.0, 0.0, 0.0, 1.0],
        [ks / Mu, bs / Mu, -ks / Mu, -bs / Mu],
    ])
    B = np.array([
        [0.0, 0.0],
        [0.0, 1.0 / Ms],
        [0.0, 0.0],
        [1.0 / Mu, -1.0 / Mu],
    ])
    C = np.array([
        [1.0, 0.0, 0.0, 0.0],   # z_s
        [0.0, 1.0, 0.0, 0.0],   # v_s
        A[1],                   # a_s
        [0.0, 0.0, 1.0, 0.0],   # z_u
        [0.0, 0.0, 0.0, 1.0],   # v_u
        A[3],                   # a_u
        [1.0, 0.0, -1.0, 0.0],  # defl = zs - zu
        [0.0, 1.0, 0.0, -1.0],  # defl_rate
    ])
    D = np.zeros((len(SPLIT_OUTPUTS), 2))
    D[2], D[5] = B[1], B[3]
    return A, B, C, D
