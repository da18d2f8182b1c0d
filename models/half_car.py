"""Half-car roll model of the paper, eqs (5)-(8).

State ``x = [α1, α̇1, α2, α̇2]`` (axle roll α1, body roll α2, rad and rad/s), inputs the
right and left suspension forces ``[Fr, Fl]`` (N, push the masses apart), disturbance
the lateral acceleration ``ay`` (m/s², positive to the right). Roll is positive when it
lifts the right side (docs/interfaces.md).

Eq (6) as printed has the track ``t`` in the suspension terms; the paper's own A and B
matrices use the spring base ``s``, and so does this module (docs/physics.md §2). Left and
right stiffness and damping are kept separate: the roll stiffness is
``(ksl + ksr) s²/4``, so an asymmetric vehicle keeps its total roll rate.
"""
from dataclasses import dataclass, fields
import math

import numpy as np

from .units import G, finite_weights, kgf_per_mm, require_finite

#: Table I weights ρ1..ρ6 of index (8), on α1², α̇1², α2², α̇2², Fr², Fl².
RHO_HALF = (16.0, 16.0, 4e4, 16.0, 1e-9, 1e-9)

#: Output names of :func:`unit_state_space`, in row order (docs/interfaces.md, HalfCarRoll).
UNIT_OUTPUTS = ("alpha_s", "omega_s", "alpha_u", "omega_u",
                "defl_r", "defl_l", "defl_rate_r", "defl_rate_l")

_KS, _KT, _MS = kgf_per_mm(42.0), kgf_per_mm(112.0), 4610.0
_BS = 2.0 * 0.35 * math.sqrt(_KS * _MS / 2.0)  # ζ = 0.35 per side on Ms/2


@dataclass(frozen=True)
class HalfCarParams:
    """Half-car parameters, Table II (rates read as kgf/mm, docs/physics.md §3).

    Attributes
    ----------
    Ms, Mu : float
        Sprung and unsprung mass, kg.
    Is, Iu : float
        Roll inertia of body and axle about their own centres of gravity, kg·m².
    ksl, ksr : float
        Left and right suspension stiffness, N/m (42 kgf/mm each).
    ktl, ktr : float
        Left and right tyre stiffness, N/m (112 kgf/mm each).
    bsl, bsr : float
        Left and right suspension damping, N·s/m (``2·0.35·√(ks·Ms/2)`` for the
        defaults; independent parameters afterwards).
    s : float
        Spring (and actuator) base, m.
    t : float
        Track width (tyre base), m.
    h1, h2 : float
        Heights of the axle's and the body's centre of gravity above the roll axis, m.
    g : float
        Gravity, m/s².
    """

    Ms: float = _MS
    Mu: float = 650.0
    Is: float = 6500.0
    Iu: float = 900.0
    ksl: float = _KS
    ksr: float = _KS
    ktl: float = _KT
    ktr: float = _KT
    bsl: float = _BS
    bsr: float = _BS
    s: float = 0.807
    t: float = 2.014
    h1: float = 0.8
    h2: float = 1.6
    g: float = G

    def __post_init__(self):
        require_finite(self)
        for f in fields(self):
            v = getattr(self, f.name)
            may_be_zero = f.name in _MAY_BE_ZERO
            if not (v >= 0.0 if may_be_zero else v > 0.0):
                bound = ">= 0" if may_be_zero else "> 0"
                raise ValueError(f"HalfCarParams.{f.name} must be {bound}, got {v!r}")


_MAY_BE_ZERO = ("bsl", "bsr", "h1", "h2")


def _roll_coefficients(p):
    """Roll stiffnesses (N·m/rad), damping (N·m·s/rad) and inertias (kg·m²) of eqs (5)-(6)."""
    k_susp = (p.ksl + p.ksr) * p.s ** 2 / 4.0
    b_susp = (p.bsl + p.bsr) * p.s ** 2 / 4.0
    k_tyre = (p.ktl + p.ktr) * p.t ** 2 / 4.0
    Is_ = p.Is + p.Ms * p.h2 ** 2  # about the roll axis: eq (7)
    Iu_ = p.Iu + p.Mu * p.h1 ** 2
    return k_susp, b_susp, k_tyre, Is_, Iu_


def state_space(p):
    """Roll dynamics of eqs (5)-(6): ``ẋ = A x + B [Fr, Fl] + E ay``.

    Parameters
    ----------
    p : HalfCarParams

    Returns
    -------
    A : ndarray, shape (4, 4)
        For ``x = [α1 (rad), α̇1 (rad/s), α2 (rad), α̇2 (rad/s)]``.
    B : ndarray, shape (4, 2)
        For ``[Fr, Fl]``, N; the body takes the moment ``+(Fr − Fl) s/2``, the axle
        the opposite one.
    E : ndarray, shape (4, 1)
        For ``ay``, m/s² (moments ``Ms ay h2`` on the body, ``Mu ay h1`` on the axle).
    """
    ks, bs, kt, Is_, Iu_ = _roll_coefficients(p)
    gs, gu = p.Ms * p.g * p.h2, p.Mu * p.g * p.h1  # gravity (overturning) stiffness
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [(-kt - ks + gu) / Iu_, -bs / Iu_, ks / Iu_, bs / Iu_],
        [0.0, 0.0, 0.0, 1.0],
        [ks / Is_, bs / Is_, (-ks + gs) / Is_, -bs / Is_],
    ])
    arm = p.s / 2.0
    B = np.array([
        [0.0, 0.0],
        [-arm / Iu_, arm / Iu_],
        [0.0, 0.0],
        [arm / Is_, -arm / Is_],
    ])
    E = np.array([[0.0], [p.Mu * p.h1 / Iu_], [0.0], [p.Ms * p.h2 / Is_]])
    return A, B, E


def unit_state_space(p):
    """The half car as a co-simulation unit: inputs ``[a_y, F_r, F_l]``.

    Parameters
    ----------
    p : HalfCarParams

    Returns
    -------
    A : ndarray, shape (4, 4)
        As :func:`state_space`.
    B : ndarray, shape (4, 3)
        ``[E, B]`` of :func:`state_space`.
    C : ndarray, shape (8, 4)
    D : ndarray, shape (8, 3)
        For ``y = UNIT_OUTPUTS`` (rad, rad/s, m, m/s), with
        ``defl_r = +(s/2)(α2 − α1)`` and ``defl_l = −(s/2)(α2 − α1)`` (docs/interfaces.md).
        ``D`` is zero: no output feeds through.
    """
    A, B, E = state_space(p)
    arm = p.s / 2.0
    C = np.array([
        [0.0, 0.0, 1.0, 0.0],    # alpha_s = α2
        [0.0, 0.0, 0.0, 1.0],    # omega_s
        [1.0, 0.0, 0.0, 0.0],    # alpha_u = α1
        [0.0, 1.0, 0.0, 0.0],    # omega_u
        [-arm, 0.0, arm, 0.0],   # defl_r
        [arm, 0.0, -arm, 0.0],   # defl_l
        [0.0, -arm, 0.0, arm],   # defl_rate_r
        [0.0, arm, 0.0, -arm],   # defl_rate_l
    ])
    return A, np.hstack([E, B]), C, np.zeros((len(UNIT_OUTPUTS), 3))


def lqr_weights(p, rho=RHO_HALF):
    """Weights of index (8): ``Q = diag(ρ1..ρ4)``, ``N = 0``, ``R = diag(ρ5, ρ6)``.

    Parameters
    ----------
    p : HalfCarParams
        Unused (the index has no cross term); kept for the same signature as the
        quarter car.
    rho : sequence of 6 float
        Default Table I.

    Returns
    -------
    Q : ndarray, shape (4, 4)
    N : ndarray, shape (4, 2)
    R : ndarray, shape (2, 2)
    """
    rho = finite_weights(rho, 6, "half-car")
    return np.diag(rho[:4]), np.zeros((4, 2)), np.diag(rho[4:])
