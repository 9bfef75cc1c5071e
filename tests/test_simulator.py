"""The bare Simulator: W1 stand and squat figures, state layout, batching, bad input."""

import a1posture
import numpy as np
import pytest

STAND = np.tile([0.0, 0.83, -1.66], 4)


def test_state_layout_and_dtypes():
    sim = a1posture.Simulator(num_envs=3, num_threads=1)
    s = sim.reset(base_height=0.32, joint_pos=STAND)
    shapes = {"base_pos": 3, "base_quat": 4, "base_linvel": 3, "base_angvel": 3, "joint_pos": 12, "joint_vel": 12, "foot_contact": 4}
    for key, k in shapes.items():
        assert s[key].shape == (3, k), key
    assert s["foot_contact"].dtype == bool
    np.testing.assert_allclose(s["base_quat"], [[1, 0, 0, 0]] * 3, atol=1e-7)
    np.testing.assert_allclose(s["joint_pos"], np.tile(STAND, (3, 1)), atol=1e-6)


def test_static_stand_height_and_sag_match_the_mujoco_reference():
    """F1: settled height and FR joint sag against the rigid-contact MuJoCo reference
    (tests/data/mujoco_f1.npz; docs/physics.md explains why not WORKLOAD.md's creeping one)."""
    from pathlib import Path

    ref = np.load(Path(__file__).parent / "data" / "mujoco_f1.npz")
    sim = a1posture.Simulator()
    sim.reset(0.32, STAND)
    for _ in range(250):
        s = sim.step(STAND)
    assert s["foot_contact"].all()
    assert abs(s["base_pos"][0, 2] - float(ref["base_pos"][-1, 2])) < 0.001
    sag = s["joint_pos"][0, :3] - STAND[:3]
    np.testing.assert_allclose(sag, ref["joint_pos"][-1, :3] - STAND[:3], atol=0.005)


def test_batched_robots_with_different_starts_evolve_independently():
    sim = a1posture.Simulator(num_envs=2, num_threads=2)
    q = np.stack([STAND, STAND + 0.1])
    sim.reset(np.array([0.32, 0.40]), q)
    for _ in range(5):
        s = sim.step(q)
    assert s["base_pos"][1, 2] > s["base_pos"][0, 2]
    one = a1posture.Simulator(num_envs=1)
    one.reset(0.32, STAND)
    for _ in range(5):
        s1 = one.step(STAND)
    np.testing.assert_array_equal(s1["base_pos"][0], s["base_pos"][0])


def test_bad_input_raises():
    with pytest.raises(TypeError, match="unexpected keyword"):
        a1posture.Simulator(stiffness=3)
    with pytest.raises(ValueError, match="num_envs"):
        a1posture.Simulator(num_envs=0)
    with pytest.raises(ValueError, match="kp"):
        a1posture.Simulator(kp=float("nan"))
    sim = a1posture.Simulator(num_envs=2)
    with pytest.raises(ValueError, match=r"joint_targets: expected shape \(2, 12\)"):
        sim.step(np.zeros((3, 12)))
    with pytest.raises(ValueError, match="finite"):
        sim.step(np.full(12, np.nan))
    with pytest.raises(TypeError, match="numeric"):
        sim.step("x")


@pytest.mark.parametrize("threads", [1, 2])
def test_core_step_time_is_part_of_the_call(threads):
    """`last_step_seconds` (what benchmarks/throughput.py subtracts to get the time outside
    Rust) is the core's own share of a step: positive, and inside the call's wall time."""
    import time

    from a1posture.vector import A1PostureVectorEnv

    sim = a1posture.Simulator(num_envs=4, num_threads=threads)
    env = A1PostureVectorEnv(num_envs=4, num_threads=threads)
    env.reset(seed=0)
    assert sim._sim.last_step_seconds == 0.0 and env._native.last_step_seconds == 0.0
    for step, native in ((lambda: sim.step(STAND), sim._sim), (lambda: env.step(np.zeros((4, 12))), env._native)):
        for _ in range(3):
            t0 = time.perf_counter()
            step()
            wall = time.perf_counter() - t0
            assert 0.0 < native.last_step_seconds < wall
