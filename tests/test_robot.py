"""Closed-form checks of the four-track robot model (eqs. 1-3, vertical sub-model, arc integration)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinepaper.sim import robot
from vinepaper.sim.robot import OMEGA, THETA, RobotParams, V, X, Y, Z

P = RobotParams()
DT = 0.05


def run(state, torque, n, params=P):
    for _ in range(n):
        state = robot.step(state, torque, params, DT)
    return state


def test_derived_constants():
    assert P.F_max == pytest.approx(0.7 * 40 * 9.80665 / 4)
    assert P.F_max == pytest.approx(68.65, abs=0.01)
    assert P.saturation_torque == pytest.approx(4.58, abs=0.01)
    assert P.terminal_speed == pytest.approx(45.8, abs=0.05)
    assert P.speed_time_constant == pytest.approx(40 / 6.0)  # m / b_v = 6.7 s
    assert P.yaw_time_constant == pytest.approx(3.0 / 0.2)  # J_z / b_omega = 15 s
    assert P.terminal_yaw_rate == pytest.approx(4 * 68.647 * 0.25 / 0.2, abs=0.01)  # 343 rad/s
    assert RobotParams(b_omega=0.4).terminal_yaw_rate == pytest.approx(P.terminal_yaw_rate / 2)
    # static equilibrium of the vertical model (docs/model.md#vertical-model: quoted as 0.1867)
    assert P.z_static == pytest.approx((10000 * 0.2 + 8000 * 0.22 - 40 * 9.80665) / 18000)
    assert P.z_static == pytest.approx(0.187, abs=5e-4)
    # derived values follow their inputs (properties, not stored fields)
    assert RobotParams(mu=0.35).F_max == pytest.approx(P.F_max / 2)


def test_params_validation():
    with pytest.raises(ValueError, match="m must be"):
        RobotParams(m=-1.0)
    with pytest.raises(ValueError, match="b_v"):
        RobotParams(b_v=float("nan"))


def test_saturation():
    f = robot.track_forces(np.array([0.1, 1.0, 4.0, -2.0]))
    np.testing.assert_allclose(f, 0.9 * np.array([0.1, 1.0, 4.0, -2.0]) / 0.06)
    for torque in (P.saturation_torque * 1.0001, 5.0, 10.0, 1e6):
        assert robot.track_forces(np.array([torque]))[0] == pytest.approx(P.F_max)
        assert robot.track_forces(np.array([-torque]))[0] == pytest.approx(-P.F_max)
    # beyond saturation, more torque gives no more acceleration
    s0 = robot.initial_state()
    a = robot.step(s0, np.full(4, 5.0))
    b = robot.step(s0, np.full(4, 10.0))
    np.testing.assert_array_equal(a, b)


def test_straight_run_matches_closed_form():
    torque = 0.3  # below saturation: F = 4.5 N per track
    force = 4 * 0.9 * torque / 0.06
    v_inf = force / P.b_v  # 3 m/s
    decay = 1 - P.b_v * DT / P.m
    state = robot.initial_state()
    xs = 0.0
    for k in range(1, 1001):
        state = robot.step(state, np.full(4, torque))
        v_k = v_inf * (1 - decay**k)
        xs += v_k * DT
        assert state[V] == pytest.approx(v_k, rel=1e-12)
    assert state[X] == pytest.approx(xs, rel=1e-12)
    assert state[Y] == 0.0 and state[THETA] == 0.0 and state[OMEGA] == 0.0
    assert state[V] == pytest.approx(v_inf, rel=0.01)  # near terminal speed after 50 s (time constant m / b_v = 6.7 s)


def test_speed_cap_forward_and_backward():
    fwd = run(robot.initial_state(), np.full(4, 10.0), 400)
    assert fwd[V] == P.v_max
    back = run(robot.initial_state(), np.full(4, -10.0), 400)
    assert back[V] == -P.v_max
    # exactly 5 m/s per step of displacement at the cap
    nxt = robot.step(fwd, np.full(4, 10.0))
    assert nxt[X] - fwd[X] == pytest.approx(P.v_max * DT)


def test_spin_on_the_spot():
    torque = np.array([-1.0, 1.0, -1.0, 1.0])  # left tracks back, right tracks forward
    f = 0.9 / 0.06
    a_const = 4 * f * P.y_offset / P.J_z
    decay = 1 - P.b_omega * DT / P.J_z
    state = robot.initial_state(x=3.0, y=2.0)
    theta = 0.0
    for k in range(1, 101):
        state = robot.step(state, torque)
        w_k = a_const * DT * (1 - decay**k) / (1 - decay)
        theta += w_k * DT
        assert state[OMEGA] == pytest.approx(w_k, rel=1e-12)
    assert state[V] == 0.0
    assert (state[X], state[Y]) == (3.0, 2.0)  # v = 0: the pose turns in place
    assert state[THETA] == pytest.approx(robot.wrap_angle(theta), abs=1e-9)
    assert -math.pi <= state[THETA] < math.pi


def test_damping_decay():
    state = robot.initial_state(v=2.0, omega=1.5)
    out = run(state, np.zeros(4), 50)
    assert out[V] == pytest.approx(2.0 * (1 - P.b_v * DT / P.m) ** 50, rel=1e-12)
    assert out[OMEGA] == pytest.approx(1.5 * (1 - P.b_omega * DT / P.J_z) ** 50, rel=1e-12)


def test_arc_is_exact_on_a_circle():
    # no damping, no torque: constant v and omega, the arc step stays on the circle of radius v / omega
    p = RobotParams(b_v=0.0, b_omega=0.0)
    v, w = 1.2, 0.8
    state = robot.initial_state(v=v, omega=w)
    centre = np.array([0.0, v / w])  # theta = 0 heads +x; turning left (omega > 0) centres on +y
    n = int(round(2 * math.pi / w / DT))
    traj = robot.simulate(state, np.zeros((n, 4)), p)
    radius = np.hypot(traj[:, X] - centre[0], traj[:, Y] - centre[1])
    np.testing.assert_allclose(radius, v / w, rtol=1e-10)
    # Euler on the same motion drifts off the circle
    euler = robot.simulate(state, np.zeros((n, 4)), p, integrator="euler")
    assert np.abs(np.hypot(euler[:, X] - centre[0], euler[:, Y] - centre[1]) - v / w).max() > 1e-3


def test_arc_and_line_agree_at_small_omega():
    base = robot.initial_state(v=1.0, theta=0.3)
    line = robot.step(base.copy(), np.zeros(4))
    for w in (1e-7, 5e-7, 2e-6, 1e-5):
        s = base.copy()
        s[OMEGA] = w
        out = robot.step(s, np.zeros(4))
        assert out[X] == pytest.approx(line[X], abs=1e-6)
        assert out[Y] == pytest.approx(line[Y], abs=1e-6)


def test_vertical_model_settles_to_static_equilibrium():
    out = run(robot.initial_state(), np.zeros(4), 400)
    assert out[Z] == pytest.approx(P.z_static, abs=1e-6)
    # it does not feed back into the planar motion
    assert out[X] == 0.0 and out[V] == 0.0


def test_batched_equals_loop(rng):
    states = np.column_stack([rng.uniform(-5, 5, (64, 2)), rng.uniform(-3, 3, 64), rng.uniform(-5, 5, 64),
                              rng.uniform(-4, 4, 64), rng.uniform(0, 0.3, 64), rng.uniform(-1, 1, 64)])
    torques = rng.uniform(-10, 10, (64, 4))
    batched = robot.step(states, torques)
    looped = np.stack([robot.step(s, t) for s, t in zip(states, torques, strict=True)])
    np.testing.assert_array_equal(batched, looped)
    # extra leading axes
    assert robot.step(states.reshape(8, 8, 7), torques.reshape(8, 8, 4)).shape == (8, 8, 7)


def test_shape_errors():
    with pytest.raises(ValueError, match=r"\(\.\.\., 7\)"):
        robot.step(np.zeros(6), np.zeros(4))
    with pytest.raises(ValueError, match=r"\(\.\.\., 4\)"):
        robot.step(np.zeros(7), np.zeros(3))
    with pytest.raises(ValueError, match="integrator"):
        robot.step(np.zeros(7), np.zeros(4), integrator="rk4")


finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(finite, min_size=7, max_size=7),
    st.lists(st.floats(-1e4, 1e4, allow_nan=False), min_size=4, max_size=4),
)
def test_random_states_and_torques_stay_finite(state, torque):
    out = robot.step(np.array(state), np.array(torque))
    assert np.isfinite(out).all()
    assert -P.v_max <= out[V] <= P.v_max
    assert -math.pi <= out[THETA] < math.pi


def test_compare_integrators_on_a_steady_turn():
    # steady state of torques (0.2, 0.3): v = 2.5 m/s, omega = 3.75 rad/s, no velocity transient at all
    torque = np.array([0.2, 0.3, 0.2, 0.3])
    state = robot.initial_state(v=2.5, omega=3.75)
    out = robot.compare_integrators(state, np.tile(torque, (200, 1)), substeps=20)
    np.testing.assert_allclose(out["arc"][:, V], 2.5)
    assert out["err_arc"].max() < 1e-9  # the arc is exact when v and omega are constant
    assert out["err_euler"].max() > 0.05  # Euler cuts every step's chord
