"""Python kinematics API: batching, FK/IK consistency, limits, feasibility, and FK vs the simulator."""

import a1posture
import numpy as np
import pytest
from a1posture import kinematics as K

LOWER = np.array([-0.802851455917, -1.0471975512, -2.69653369433])
UPPER = np.array([0.802851455917, 4.18879020479, -0.916297857297])


def random_q(rng, n):
    # Thigh kept in the foot-below-hip range so FK targets are unique IK solutions.
    lo = np.array([LOWER[0], -0.9, LOWER[2]])
    hi = np.array([UPPER[0], 2.0, UPPER[2]])
    return rng.uniform(lo, hi, size=(n, 4, 3))


def test_leg_fk_ik_round_trip_to_1e9(rng):
    q = random_q(rng, 500)
    p = K.leg_fk(q)
    q2, ok = K.leg_ik(p)
    assert ok.shape == (500, 4)
    assert np.all(ok)
    np.testing.assert_allclose(K.leg_fk(q2), p, atol=1e-9)


def test_batching_keeps_leading_dimensions(rng):
    q = random_q(rng, 6).reshape(2, 3, 4, 3)
    assert K.leg_fk(q).shape == (2, 3, 4, 3)
    q12, feas = K.posture_ik(np.zeros((2, 3)), 0.0, 0.0, 0.28)
    assert q12.shape == (2, 3, 12) and feas.shape == (2, 3)
    q1, f1 = K.posture_ik(0.0, 0.0, 0.0, 0.28)
    assert q1.shape == (12,) and f1.shape == () and bool(f1)


def test_feet_stay_on_the_ground_for_random_feasible_postures(rng):
    lo, hi = K.posture_limits()
    p = rng.uniform(lo, hi, size=(2000, 4))
    q, feasible = K.posture_ik(p[:, 0], p[:, 1], p[:, 2], p[:, 3])
    assert feasible.sum() > 200
    feet_hip = K.leg_fk(q[feasible].reshape(-1, 4, 3))
    hips = np.array([[0.183, -0.047, 0], [0.183, 0.047, 0], [-0.183, -0.047, 0], [-0.183, 0.047, 0]])
    for pi, fh in zip(p[feasible], feet_hip):
        r, pt, y, h = pi
        cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(pt), np.sin(pt), np.cos(y), np.sin(y)
        R = (
            np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
            @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
            @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        )
        world = (R @ (fh + hips).T).T + np.array([0, 0, h])
        np.testing.assert_allclose(world, K.nominal_feet(), atol=1e-9)


def test_angles_stay_within_limits_and_finite_for_absurd_commands(rng):
    p = np.concatenate([rng.uniform(-10, 10, size=(500, 4)), [[np.pi, 3.0, -7.0, 5.0], [0, 0, 0, -1.0]]])
    q, feasible = K.posture_ik(p[:, 0], p[:, 1], p[:, 2], p[:, 3])
    assert np.all(np.isfinite(q))
    q = q.reshape(-1, 4, 3)
    assert np.all(q >= LOWER - 1e-12) and np.all(q <= UPPER + 1e-12)
    assert not feasible[-2:].any()
    qi, ok = K.leg_ik(rng.uniform(-2, 2, size=(300, 4, 3)))
    assert np.all(np.isfinite(qi)) and np.all(qi >= LOWER - 1e-12) and np.all(qi <= UPPER + 1e-12)


def test_project_clamps_infeasible_and_keeps_feasible():
    p, clamped = K.project([0.0, 0.6], [0.0, 0.5], [0.0, 0.8], [0.28, 0.14])
    assert clamped.tolist() == [False, True]
    np.testing.assert_array_equal(p[0], [0.0, 0.0, 0.0, 0.28])
    _, feasible = K.posture_ik(*p[1])
    assert bool(feasible)


def test_feasible_range_of_each_axis_brackets_its_limit():
    nom = K.nominal_posture()
    for axis in range(4):
        lo, hi = K.feasible_range(axis, *nom)
        assert lo < nom[axis] < hi
        inside = nom.copy()
        inside[axis] = hi - 1e-4
        assert bool(K.posture_ik(*inside)[1])
    # Fully stretched legs leave no room to roll.
    lo, hi = K.feasible_range("roll", 0.0, 0.0, 0.0, 0.375)
    assert hi - lo < K.feasible_range("roll", *nom)[1] - K.feasible_range("roll", *nom)[0]


def test_bad_input_gets_clear_errors():
    with pytest.raises(ValueError, match=r"expected shape \(\.\.\., 4, 3\)"):
        K.leg_fk(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="finite"):
        K.posture_ik(np.nan, 0, 0, 0.28)
    with pytest.raises(TypeError, match="numeric"):
        K.posture_ik("a", 0, 0, 0.28)
    with pytest.raises(ValueError, match="broadcast"):
        K.posture_ik(np.zeros(2), np.zeros(3), 0, 0.28)
    with pytest.raises(ValueError, match="axis"):
        K.feasible_range("twist", 0, 0, 0, 0.28)


def test_analytic_fk_matches_simulator_link_poses(rng):
    """Foot centre from the simulator's link poses vs leg_fk, to 1e-5 m (f32 physics)."""
    sim = a1posture.Simulator(num_envs=1)
    for _ in range(20):
        q = random_q(rng, 1)[0]
        sim.reset(base_height=1.0, joint_pos=q.reshape(12))
        poses = sim.link_poses(0)
        trunk = poses[0]
        np.testing.assert_allclose(trunk[3:], [1, 0, 0, 0], atol=1e-6)
        for leg in range(4):
            hip = poses[1 + 3 * leg]
            calf = poses[3 + 3 * leg]
            w, x, y, z = calf[3:]
            R = np.array(
                [
                    [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
                ]
            )
            foot = calf[:3] + R @ np.array([0, 0, -0.2])
            np.testing.assert_allclose(foot - hip[:3], K.leg_fk(q)[leg], atol=1e-5)
