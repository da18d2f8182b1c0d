"""LQR units: the state feedback ``F = -K x`` of eqs (9)-(11), K from the parameters.

K is computed once, when initialization ends, from the vehicle parameters and the
weights of index (4) or (8); it is exposed as calculated parameters. The demand is
algebraic in the measured states (direct feedthrough).
"""
from models import half_car, quarter_car
from models.lqr import SAMPLES_PER_PERIOD, LqrError, emulation_step, lqr
from fmus.base import (UnitError, UnitSlave, calculated_parameter, input_, output,
                       parameter, parameters_of, params_from)
from fmus.half_car import HALF_CAR_META
from fmus.quarter_car import VEHICLE_META


def _variables(params_cls, meta, *, rho, rho_units, index, inputs, outputs, gains):
    """Declarations of an LQR unit, in the order of its value references.

    The vehicle parameters ``params_cls`` (with ``meta``), the weights ``rho1..`` of
    index (``index``), the measured states ``inputs`` (name, unit, description), the
    force demands ``outputs`` (name, description; N, fed through from every input) and
    the gains ``gains`` (name, unit, description).
    """
    weights = tuple(parameter(f"rho{i + 1}", w, u,
                              f"Weight rho{i + 1} of index ({index}) (Table I)", min=0.0)
                    for i, (w, u) in enumerate(zip(rho, rho_units)))
    depends = tuple(name for name, _, _ in inputs)
    return (parameters_of(params_cls, meta) + weights
            + tuple(input_(name, unit, text) for name, unit, text in inputs)
            + tuple(output(name, "N", text, depends=depends) for name, text in outputs)
            + tuple(calculated_parameter(name, unit, text) for name, unit, text in gains))


def _gain(slave, model, params_cls, state_space, n_rho):
    """K of ``model`` (``quarter_car`` or ``half_car``) from the slave's parameters."""
    p = params_from(slave, params_cls)
    A, B, _ = state_space(p)
    rho = [getattr(slave, f"rho{i + 1}") for i in range(n_rho)]
    try:
        Q, N, R = model.lqr_weights(p, rho)
    except ValueError as e:
        raise UnitError(f"{slave.instance_name}: {e}") from None
    try:
        return lqr(A, B, Q, R, N).K
    except LqrError as e:
        raise UnitError(f"{slave.instance_name}: {e}") from None


def _max_step(model, params_cls, state_space):
    """``MAX_STEP`` of an LQR unit, from its default parameters (at build time)."""
    p = params_cls()
    A, B, _ = state_space(p)
    Q, N, R = model.lqr_weights(p)
    poles = lqr(A, B, Q, R, N).poles
    h = emulation_step(poles)
    f = 1.0 / (SAMPLES_PER_PERIOD * h)
    return (h, f"the continuous-time LQR applied with its force held over a step: "
               f"{SAMPLES_PER_PERIOD:g} steps per period of the fastest closed-loop mode "
               f"({f:.2f} Hz with the default parameters; models/lqr.py emulation_step)")


class LqrQuarterCar(UnitSlave):
    """FMU ``LqrQuarterCar``: ``F_des = -K [defl, v_s, defl_tyre, v_u]``."""

    DESCRIPTION = ("LQR of the quarter car (Bhandari & Subramanian 2010, eqs 4, 9-11): "
                   "force demand from the measured states, K from the vehicle "
                   "parameters and the weights rho1..rho4")
    VARIABLES = _variables(
        quarter_car.QuarterCarParams, VEHICLE_META, rho=quarter_car.RHO_QUARTER,
        rho_units=("s-4", "s-2", "s-4", "s-2"), index=4,
        inputs=(("defl", "m", "Suspension deflection z_s - z_u (state x1)"),
                ("v_s", "m/s", "Sprung mass velocity (state x2)"),
                ("defl_tyre", "m", "Tyre deflection variable z_u - z_r (state x3)"),
                ("v_u", "m/s", "Unsprung mass velocity (state x4)")),
        outputs=(("F_des", "Demanded actuator force, positive pushing apart"),),
        gains=[(f"K{i + 1}", u, f"LQR gain on state x{i + 1}")
               for i, u in enumerate(("N/m", "N.s/m", "N/m", "N.s/m"))])
    MAX_STEP = staticmethod(lambda: _max_step(quarter_car, quarter_car.QuarterCarParams,
                                              quarter_car.paper_state_space))

    def build(self):
        self.gain = _gain(self, quarter_car, quarter_car.QuarterCarParams,
                          quarter_car.paper_state_space, 4)[0]
        for i, k in enumerate(self.gain):
            setattr(self, f"K{i + 1}", float(k))
        # plain floats: -K x on 4 scalars costs 0.4 µs, as numpy 6.5 µs (every step)
        self._k = tuple(float(k) for k in self.gain)

    def compute_outputs(self):
        k1, k2, k3, k4 = self._k
        self.F_des = -(k1 * self.defl + k2 * self.v_s + k3 * self.defl_tyre
                       + k4 * self.v_u)


class LqrHalfCar(UnitSlave):
    """FMU ``LqrHalfCar``: ``[F_r_des, F_l_des] = -K [alpha_u, omega_u, alpha_s, omega_s]``."""

    DESCRIPTION = ("LQR of the half car in roll (Bhandari & Subramanian 2010, eqs 7-8): "
                   "right/left force demands from the roll states, K from the vehicle "
                   "parameters and the weights rho1..rho6")
    VARIABLES = _variables(
        half_car.HalfCarParams, HALF_CAR_META, rho=half_car.RHO_HALF,
        rho_units=("1", "s2", "1", "s2", "N-2", "N-2"), index=8,
        inputs=(("alpha_u", "rad", "Axle roll angle (state x1)"),
                ("omega_u", "rad/s", "Axle roll rate (state x2)"),
                ("alpha_s", "rad", "Body roll angle (state x3)"),
                ("omega_s", "rad/s", "Body roll rate (state x4)")),
        outputs=(("F_r_des", "Demanded right actuator force"),
                 ("F_l_des", "Demanded left actuator force")),
        gains=[(f"K_{side}_{i + 1}", u, f"LQR gain of the {name} force on state x{i + 1}")
               for side, name in (("r", "right"), ("l", "left"))
               for i, u in enumerate(("N/rad", "N.s/rad", "N/rad", "N.s/rad"))])
    MAX_STEP = staticmethod(lambda: _max_step(half_car, half_car.HalfCarParams,
                                              half_car.state_space))

    def build(self):
        self.gain = _gain(self, half_car, half_car.HalfCarParams, half_car.state_space, 6)
        for row, side in enumerate("rl"):
            for i, k in enumerate(self.gain[row]):
                setattr(self, f"K_{side}_{i + 1}", float(k))
        self._k = tuple(tuple(float(k) for k in row) for row in self.gain)

    def compute_outputs(self):
        # plain floats, as in LqrQuarterCar: numpy on four scalars costs ~15x more
        x = (self.alpha_u, self.omega_u, self.alpha_s, self.omega_s)
        (a1, a2, a3, a4), (b1, b2, b3, b4) = self._k
        self.F_r_des = -(a1 * x[0] + a2 * x[1] + a3 * x[2] + a4 * x[3])
        self.F_l_des = -(b1 * x[0] + b2 * x[1] + b3 * x[2] + b4 * x[3])
