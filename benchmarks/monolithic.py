"""The quarter-car pneumatic closed loop as one ODE, no FMI: the price of co-simulation.

The same physics as ``examples/quarter_car_pneumatic.ssd``, from the same ``models``
functions: the quarter car of eqs (1)-(2) driven by the point-contact tyre, the LQR
demand ``F_des = -K x`` of eqs (9)-(11), the pressure law of eqs (20)-(23), the
regulator, orifice and chamber of eqs (12)-(19) and the isothermal reservoir. Two ways:

- :func:`simulate_ode`: one continuous ODE, ``scipy.integrate.solve_ivp``. The Ṗbdes
  estimate is the continuous form of the controller's filter, ``s / (tau_d s + 1)``,
  whose backward-Euler discretisation the controller unit uses; so this is the limit
  of the co-simulation as the step goes to zero, not a copy of its sampled law.
- :func:`simulate_stepped`: the ``models`` objects stepped in a plain Python loop at the
  co-simulation's steps (1 ms, controller and actuator too): the physics' own
  cost per step, without the FMI layer and the master.

State of the ODE (SI): ``[zs, vs, zu, vu, pb, m_res, pf]``, ``pf`` the filter state.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.integrate import solve_ivp

from models import (actuator, lqr, pneumatic, pressure_control, quarter_car, reservoir, road,
                    tyre)

STATE = ("z_s", "v_s", "z_u", "v_u", "p", "m_res", "p_filter")


class QuarterCarPneumatic:
    """Parameters and right-hand side of the closed loop (defaults of every model).

    Parameters
    ----------
    road_params : models.road.RoadParams
        The road input (the example's half-cosine bump by default).
    """

    def __init__(self, road_params=None):
        self.car = quarter_car.QuarterCarParams()
        self.tyre = tyre.TyreParams()
        self.pn = pneumatic.PneumaticParams()
        self.ctl = pressure_control.PressureControlParams()
        self.res = reservoir.ReservoirParams()
        self.road = road.Road(road_params or road.RoadParams(
            kind="bump", amplitude=0.05, t0=0.5, duration=0.25))
        A, B, _ = quarter_car.paper_state_space(self.car)
        Q, N, R = quarter_car.lqr_weights(self.car)
        self.K = lqr.lqr(A, B, Q, R, N).K.ravel()
        self.A, self.B, _, _ = quarter_car.split_state_space(self.car)

    def x0(self):
        """Equilibrium start: chamber at the preload, reservoir full, filter at rest."""
        pn, res = self.pn, self.res
        p0 = pn.p_atm + pn.p_bias
        m0 = res.p0 * res.V / (res.R * res.T0)
        return np.array([0.0, 0.0, 0.0, 0.0, p0, m0, self.desired_pressure(0.0, res.p0)])

    def desired_pressure(self, F_des, p_supply):
        """``Pbdes = Patm + Pbias + F_des/Ab`` clipped to ``[Patm, p_supply]``, Pa (§5)."""
        pn = self.pn
        return min(max(pn.p_atm + pn.p_bias + F_des / pn.Ab, pn.p_atm), max(p_supply, pn.p_atm))

    def v_reg(self, p_des, p_des_rate, pb, defl, defl_rate, p_supply):
        """Regulator command of eqs (22), (23), (12) inverted, V."""
        pn = self.pn
        p_dot = p_des_rate + self.ctl.C * (p_des - pb)                           # eq (22)
        AP = pressure_control.required_area(pn, p_dot, pb, p_supply,
                                            pneumatic.chamber_height(pn, defl), defl_rate)
        return pressure_control.regulator_voltage(pn, AP, pb)

    def rhs(self, t, x):
        """Time derivative of the state ``x`` at ``t`` (s)."""
        zs, vs, zu, vu, pb, m_res, pf = x
        pn, res = self.pn, self.res
        z_r, v_r = self.road.zv(t)
        F_tyre, _ = tyre.tyre_force(self.tyre, zu, vu, float(z_r), float(v_r))
        F_des = -(self.K[0] * (zs - zu) + self.K[1] * vs + self.K[2] * (zu - z_r)
                  + self.K[3] * vu)
        p_supply = m_res * res.R * res.T0 / res.V
        p_des = self.desired_pressure(F_des, p_supply)
        tau = self.ctl.tau_d
        p_des_rate = (p_des - pf) / tau
        defl, defl_rate = zs - zu, vs - vu
        v = self.v_reg(p_des, p_des_rate, pb, defl, defl_rate, p_supply)
        pb_dot, m_dot, _ = pneumatic.held_rates(pn, v, p_supply,
                                                pneumatic.chamber_height(pn, defl),
                                                defl_rate)(0.0, pb)
        F_act = (pb - pn.p_atm - pn.p_bias) * pn.Ab
        A, B = self.A, self.B
        car = A @ x[:4] + B[:, 0] * F_tyre + B[:, 1] * F_act
        return [car[0], car[1], car[2], car[3], pb_dot, -max(m_dot, 0.0), p_des_rate]


def simulate_ode(stop=20.0, dt=1e-3, rtol=1e-6, atol=None, model=None):
    """Integrate the closed loop with ``solve_ivp`` (LSODA); samples every ``dt`` s.

    Returns
    -------
    t : ndarray
    x : ndarray, shape (len(t), 7)
        The state of :data:`STATE`.
    nfev : int
        Right-hand-side evaluations.
    """
    m = model or QuarterCarPneumatic()
    if atol is None:  # per state: m, m/s, m, m/s, Pa, kg, Pa
        atol = [1e-8, 1e-7, 1e-8, 1e-7, 1e-2, 1e-8, 1e-2]
    t_eval = np.linspace(0.0, stop, round(stop / dt) + 1)
    sol = solve_ivp(m.rhs, (0.0, stop), m.x0(), method="LSODA", t_eval=t_eval,
                    rtol=rtol, atol=atol, max_step=0.01)
    if not sol.success:
        raise RuntimeError(f"monolithic ODE: {sol.message}")
    return sol.t, sol.y.T, sol.nfev


def simulate_stepped(stop=20.0, step=1e-3, substeps=1, model=None):
    """The ``models`` objects in a plain loop at the co-simulation's steps, no FMI.

    The schedule of the master for the example: every 1 ms the car (exact ZOH), tyre,
    LQR and reservoir step with their inputs held; the controller and actuator take
    ``substeps`` sub-steps exchanging ``v_reg`` and ``p`` at each.

    Returns
    -------
    t : ndarray
    z_s, p : ndarray
        Sprung-mass position (m) and chamber pressure (Pa) at each base step.
    """
    from models.linear import LinearUnit

    m = model or QuarterCarPneumatic()
    A, B, C, D = quarter_car.split_state_space(m.car)
    car = LinearUnit(A, B, C, D)
    act = actuator.Actuator(m.pn)
    ctl = pressure_control.PressureController(m.ctl, m.pn)
    res = reservoir.Reservoir(m.res)
    n = round(stop / step)
    h = step / substeps
    out_z, out_p = np.empty(n + 1), np.empty(n + 1)
    out_z[0], out_p[0] = 0.0, act.p
    K = m.K
    F_act = act.F_act
    for k in range(n):
        t = k * step
        z_r, v_r = m.road.zv(t)
        zs, vs, zu, vu = car.x
        F_tyre, _ = tyre.tyre_force(m.tyre, zu, vu, float(z_r), float(v_r))
        F_des = -(K[0] * (zs - zu) + K[1] * vs + K[2] * (zu - z_r) + K[3] * vu)
        defl, defl_rate, p_supply = zs - zu, vs - vu, res.p_supply
        m_in = 0.0
        for _ in range(substeps):
            v, _ = ctl.output(F_des, act.p, defl, defl_rate, p_supply)
            act.step(v, defl, defl_rate, p_supply, h)
            ctl.advance(h)
            m_in += act.m_dot * h
        car.step(np.array([F_tyre, F_act]), step)
        res.step(m_in / step, step)
        F_act = act.F_act
        out_z[k + 1], out_p[k + 1] = car.x[0], act.p
    return np.linspace(0.0, stop, n + 1), out_z, out_p


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.monolithic",
                                 description="time the monolithic quarter-car pneumatic loop")
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--mode", choices=("ode", "stepped"), default="ode")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.mode == "ode":
        t, x, nfev = simulate_ode(args.stop)
        info = {"nfev": int(nfev), "z_s_peak": float(np.max(np.abs(x[:, 0])))}
    else:
        t, z, p = simulate_stepped(args.stop)
        info = {"z_s_peak": float(np.max(np.abs(z)))}
    print(json.dumps({"run": time.perf_counter() - t0, **info}))


if __name__ == "__main__":
    main()
