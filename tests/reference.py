"""Independent references for the tests, typed in from the paper's equations and Table
II (docs/physics.md §1-3), never taken from models/: the quarter car of eqs (1)-(3), its
LQR of index (4) by python-control, and the half car in roll of eqs (5)-(6).
"""
import math

import numpy as np

KGF_MM = 9806.65                 # N/m per kgf/mm (Table II's rates, docs/physics.md §3)
G = 9.81

#: one side of the Table II axle: Ms, Mu (kg), ks, kt (N/m), bs (N·s/m, ζ = 0.35)
QC = {"Ms": 2305.0, "Mu": 325.0, "ks": 42 * KGF_MM, "kt": 112 * KGF_MM,
      "bs": 2 * 0.35 * math.sqrt(42 * KGF_MM * 2305.0)}


def quarter_car(Ms=QC["Ms"], Mu=QC["Mu"], ks=QC["ks"], kt=QC["kt"], bs=QC["bs"]):
    """(A, B) of eqs (1)-(3): x = [zs − zu, żs, zu − zr, żu], u = Fa."""
    A = np.array([[0, 1, 0, -1], [-ks / Ms, -bs / Ms, 0, bs / Ms], [0, 0, 0, 1],
                  [ks / Mu, bs / Mu, -kt / Mu, -bs / Mu]])
    B = np.array([[0], [1 / Ms], [0], [-1 / Mu]])
    return A, B


def quarter_car_lqr_gain(rho=(1e4, 100.0, 1.5e5, 100.0), **params):
    """K (1×4) of index (4) with Table I weights: z̈s² + Σ ρi xi², the cross term N from
    z̈s = C1 x + D1 Fa, solved by python-control's ``lqr``."""
    import control

    A, B = quarter_car(**params)
    C1, D1 = A[1:2], B[1:2]
    Q = C1.T @ C1 + np.diag(rho)
    K, _, _ = control.lqr(A, B, Q, D1.T @ D1, C1.T @ D1)
    return np.asarray(K)


def half_car(Ms=4610.0, Mu=650.0, Is=6500.0, Iu=900.0, s=0.807, t=2.014, h1=0.8, h2=1.6):
    """(A, B, E) of eqs (5)-(6) for Table II: x = [α1, α̇1, α2, α̇2], u = [Fr, Fl],
    w = ay. α̈1 Iu' = −kt α1 + Mu g h1 α1 + ks (α2 − α1) + bs (α̇2 − α̇1) + Mu h1 ay
    − (s/2)(Fr − Fl), α̈2 Is' = −ks (α2 − α1) − bs (α̇2 − α̇1) + Ms g h2 α2 + Ms h2 ay
    + (s/2)(Fr − Fl), with Is' = Is + Ms h2², Iu' = Iu + Mu h1², ks = 2·42 kgf/mm·s²/4,
    kt = 2·112 kgf/mm·t²/4, bs = 2·(2·0.35·√(42 kgf/mm·Ms/2))·s²/4."""
    k_s, k_t = 2 * 42 * KGF_MM * s ** 2 / 4, 2 * 112 * KGF_MM * t ** 2 / 4
    b_s = 2 * (2 * 0.35 * math.sqrt(42 * KGF_MM * Ms / 2)) * s ** 2 / 4
    Isp, Iup = Is + Ms * h2 ** 2, Iu + Mu * h1 ** 2
    A = np.array([[0, 1, 0, 0],
                  [(-k_t - k_s + Mu * G * h1) / Iup, -b_s / Iup, k_s / Iup, b_s / Iup],
                  [0, 0, 0, 1],
                  [k_s / Isp, b_s / Isp, (-k_s + Ms * G * h2) / Isp, -b_s / Isp]])
    B = np.array([[0, 0], [-s / 2 / Iup, s / 2 / Iup], [0, 0], [s / 2 / Isp, -s / 2 / Isp]])
    E = np.array([0, Mu * h1 / Iup, 0, Ms * h2 / Isp])
    return A, B, E
