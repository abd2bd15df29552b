r"""The four-track (skid-steer) vineyard robot: parameters and one batched integration step.

State and input
---------------
The state is an array of shape ``(..., 7)``::

    [x, y, theta, v, omega, z, z_dot]
     m  m  rad    m/s rad/s m  m/s

with ``theta = 0`` pointing down the map's rows (+x) and ``theta = pi/2`` along its columns (+y). The input is
the four motor torques ``(..., 4)`` ``[M_FL, M_FR, M_RL, M_RR]`` in N m.

Dynamics (paper Sec. 3.1)
-------------------------
.. math::

    F_i &= \mathrm{clip}(\eta_{drive} M_i / r_s, -F_{max}, F_{max}),\quad F_{max} = \mu m g / 4
        && \text{(eqs. 1--2)}\\
    a_{long} &= (F_L + F_R - b_v v) / m,\quad a_{yaw} = ((F_R - F_L) y_{offset} - b_\omega \omega) / J_z
        && \text{(eq. 3)}\\
    \ddot z &= (-k_s (z - z_{eq}) - c_s \dot z + k_p (z_{cmd} - z) - k_d \dot z - m g) / m
        && \text{(vertical sub-model)}

with ``F_L = F_FL + F_RL`` and ``F_R = F_FR + F_RR``. One step of ``dt`` is semi-implicit: the velocities are
updated first (``v`` clipped to the 5 m/s cap), then the pose is moved with the *new* ``v`` and ``omega``
along the exact circular arc about the instantaneous centre of rotation, or along a straight line when
``|omega| < 1e-6``; finally ``z`` moves with the new ``z_dot`` and ``theta`` is wrapped to ``[-pi, pi)``. The
vertical sub-model does not feed back into the planar motion.

Everything is vectorised over the leading axes: one call steps any number of robots. The arithmetic runs in
a compiled loop (:mod:`vinepaper.sim._kernels`, numba) shared with the MDP, so there is one implementation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from vinepaper.sim import _kernels

#: Names of the seven state components, in order.
STATE_FIELDS = ("x", "y", "theta", "v", "omega", "z", "z_dot")
X, Y, THETA, V, OMEGA, Z, Z_DOT = range(7)
#: Names of the four torque inputs, in order.
TORQUE_FIELDS = ("FL", "FR", "RL", "RR")
DT = 0.05  # [s] control and integration step (Sec. 3.1)


@dataclass(frozen=True)
class RobotParams:
    """Physical constants of the tracked robot (SI units; values from the authors' model,
    docs/model.md#robot-constants)."""

    m: float = 40.0  # [kg] mass (eqs. 2, 3)
    J_z: float = 3.0  # [kg m^2] yaw inertia (eq. 3)
    y_offset: float = 0.25  # [m] half distance between left and right tracks (eq. 3)
    r_s: float = 0.06  # [m] drive radius (eq. 1)
    mu: float = 0.7  # [-] friction coefficient, constant over terrain (eq. 2)
    eta_drive: float = 0.9  # [-] gearbox efficiency (eq. 1)
    b_v: float = 6.0  # [N s/m] linear damping (eq. 3)
    b_omega: float = 0.2  # [N m s/rad] yaw damping (eq. 3)
    g: float = 9.80665  # [m/s^2] gravitational acceleration (eq. 2)
    k_s: float = 10000.0  # [N/m] suspension stiffness (vertical sub-model)
    c_s: float = 200.0  # [N s/m] suspension damping (vertical sub-model)
    z_eq: float = 0.20  # [m] suspension rest height (vertical sub-model)
    z_cmd: float = 0.22  # [m] commanded chassis height (vertical sub-model)
    k_p: float = 8000.0  # [N/m] active height controller, proportional gain
    k_d: float = 300.0  # [N s/m] active height controller, derivative gain
    v_max: float = 5.0  # [m/s] forward-speed cap (Sec. 3.2, after eq. 7)
    omega_eps: float = 1e-6  # [rad/s] below this |omega| the pose integrates along a straight line

    def __post_init__(self) -> None:
        from vinepaper.config import check_fields

        check_fields(self)  # numbers, not strings: a clear message before any comparison
        for name in ("m", "J_z", "y_offset", "r_s", "mu", "eta_drive", "g", "v_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"RobotParams.{name} must be a positive finite number, got {value!r}")
        for name in ("b_v", "b_omega", "k_s", "c_s", "k_p", "k_d", "omega_eps", "z_eq", "z_cmd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"RobotParams.{name} must be a non-negative finite number, got {value!r}")
        if self.eta_drive > 1:
            raise ValueError(f"RobotParams.eta_drive is an efficiency in (0, 1], got {self.eta_drive!r}")

    @property
    def F_max(self) -> float:
        """[N] traction limit of one track, mu m g / 4 (eq. 2)."""
        return self.mu * self.m * self.g / 4.0

    @property
    def saturation_torque(self) -> float:
        """[N m] the motor torque at which one track's force saturates, F_max r_s / eta_drive."""
        return self.F_max * self.r_s / self.eta_drive

    @property
    def terminal_speed(self) -> float:
        """[m/s] steady forward speed with all four tracks saturated, 4 F_max / b_v, before the speed cap."""
        return 4.0 * self.F_max / self.b_v if self.b_v > 0 else math.inf

    @property
    def speed_time_constant(self) -> float:
        """[s] time constant of the forward speed's first-order response, m / b_v (eq. 3)."""
        return self.m / self.b_v if self.b_v > 0 else math.inf

    @property
    def yaw_time_constant(self) -> float:
        """[s] time constant of the yaw rate's first-order response, J_z / b_omega (eq. 3)."""
        return self.J_z / self.b_omega if self.b_omega > 0 else math.inf

    @property
    def terminal_yaw_rate(self) -> float:
        """[rad/s] steady yaw rate with the tracks saturated against each other, 4 F_max y_offset / b_omega
        (nothing caps it)."""
        return 4.0 * self.F_max * self.y_offset / self.b_omega if self.b_omega > 0 else math.inf

    @property
    def z_static(self) -> float:
        """[m] static equilibrium of the vertical sub-model (z'' = 0, z' = 0)."""
        return (self.k_s * self.z_eq + self.k_p * self.z_cmd - self.m * self.g) / (self.k_s + self.k_p)


DEFAULT_PARAMS = RobotParams()


@lru_cache(maxsize=64)
def _param_vector(params: RobotParams) -> np.ndarray:
    return _kernels.robot_vector(params)


def track_forces(torque: np.ndarray, params: RobotParams = DEFAULT_PARAMS) -> np.ndarray:
    """Tangential track forces [N], ``(..., 4)``, saturated by friction (eqs. 1-2)."""
    f_max = params.F_max
    force = np.asarray(torque, dtype=np.float64) * (params.eta_drive / params.r_s)
    return np.minimum(np.maximum(force, -f_max), f_max)


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Wrap angles to ``[-pi, pi)``."""
    return np.mod(np.asarray(theta) + np.pi, 2.0 * np.pi) - np.pi


def _check(state: np.ndarray, torque: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    state = np.asarray(state, dtype=np.float64)
    torque = np.asarray(torque, dtype=np.float64)
    if state.shape[-1:] != (7,):
        raise ValueError(f"state must have shape (..., 7) [x, y, theta, v, omega, z, z_dot], got {state.shape}")
    if torque.shape[-1:] != (4,):
        raise ValueError(f"torque must have shape (..., 4) [M_FL, M_FR, M_RL, M_RR], got {torque.shape}")
    return state, torque


def step(
    state: np.ndarray,
    torque: np.ndarray,
    params: RobotParams = DEFAULT_PARAMS,
    dt: float = DT,
    *,
    integrator: str = "arc",
) -> np.ndarray:
    """Advance the robot by one step of ``dt`` seconds.

    :param state: ``(..., 7)`` states ``[x, y, theta, v, omega, z, z_dot]`` (m, m, rad, m/s, rad/s, m, m/s).
    :param torque: ``(..., 4)`` motor torques [N m]; broadcast against ``state``'s leading axes. No torque
        limit is applied here (the MDP clips actions to +-10 N m); friction saturation is (eqs. 1-2).
    :param params: the robot's constants.
    :param dt: [s] step length.
    :param integrator: ``"arc"`` (the paper's exact arc about the instantaneous centre of rotation) or
        ``"euler"`` (plain forward Euler on the pose, for comparison in notebook 01).
    :return: the new ``(..., 7)`` state, a new array.
    """
    state, torque = _check(state, torque)
    if integrator not in ("arc", "euler"):
        raise ValueError(f"unknown integrator {integrator!r}: use 'arc' (the paper's) or 'euler'")
    shape = np.broadcast_shapes(state.shape[:-1], torque.shape[:-1])
    flat_state = np.ascontiguousarray(np.broadcast_to(state, shape + (7,))).reshape(-1, 7)
    flat_torque = np.ascontiguousarray(np.broadcast_to(torque, shape + (4,))).reshape(-1, 4)
    out = np.empty_like(flat_state)
    _kernels.robot_step(flat_state, flat_torque, _param_vector(params), float(dt), integrator == "arc", out)
    return out.reshape(shape + (7,))


def initial_state(x=0.0, y=0.0, theta=0.0, v=0.0, omega=0.0, z=0.0, z_dot=0.0) -> np.ndarray:
    """A state array ``(..., 7)`` from its components (broadcast). Episodes start at z = 0, z' = 0 as in the code."""
    parts = np.broadcast_arrays(*(np.asarray(c, dtype=np.float64) for c in (x, y, theta, v, omega, z, z_dot)))
    return np.stack(parts, axis=-1)


def simulate(
    state: np.ndarray,
    torques: np.ndarray,
    params: RobotParams = DEFAULT_PARAMS,
    dt: float = DT,
    *,
    integrator: str = "arc",
) -> np.ndarray:
    """Roll ``step`` over a torque sequence.

    :param state: ``(..., 7)`` initial state.
    :param torques: ``(T, ..., 4)`` torque per step (or ``(T, 4)`` broadcast to every robot).
    :return: ``(T + 1, ..., 7)`` states, the initial one first.
    """
    state = np.asarray(state, dtype=np.float64)
    torques = np.asarray(torques, dtype=np.float64)
    out = [state]
    for tau in torques:
        state = step(state, tau, params, dt, integrator=integrator)
        out.append(state)
    return np.stack(out)


def compare_integrators(state: np.ndarray, torques: np.ndarray, params: RobotParams = DEFAULT_PARAMS,
                        dt: float = DT, substeps: int = 100) -> dict[str, np.ndarray]:
    """Position error of the arc and plain-Euler pose integration against a fine-step reference.

    The torques are held constant over each control step (zero-order hold); the reference integrates the
    same inputs with ``dt / substeps``. Both schemes share the semi-implicit velocity update, so their
    difference is the pose integration alone.

    :param state: ``(7,)`` initial state.
    :param torques: ``(T, 4)`` torque per control step.
    :return: ``t (T+1,)``, states ``arc``, ``euler``, ``reference`` ``(T+1, 7)`` and position errors
        ``err_arc``, ``err_euler`` ``(T+1,)`` in metres.
    """
    torques = np.asarray(torques, dtype=np.float64)
    arc = simulate(state, torques, params, dt, integrator="arc")
    euler = simulate(state, torques, params, dt, integrator="euler")
    fine = simulate(state, np.repeat(torques, substeps, axis=0), params, dt / substeps, integrator="arc")
    ref = fine[::substeps]
    err = lambda s: np.hypot(s[:, X] - ref[:, X], s[:, Y] - ref[:, Y])  # noqa: E731
    return {"t": np.arange(len(arc)) * dt, "arc": arc, "euler": euler, "reference": ref,
            "err_arc": err(arc), "err_euler": err(euler)}
