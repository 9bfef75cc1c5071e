"""What bad input does: model files, reset states, settings, render sizes, integers, panics,
joint angles, failed calls and Ctrl-C.

Each test is named for the behaviour it pins; docs/robustness.md lists the rules.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import a1posture
import numpy as np
import pytest
from _scripts import import_script
from a1posture import _native

REPO = Path(__file__).resolve().parents[1]
MODEL = REPO / "rust" / "core" / "assets" / "a1.urdf"
STAND = np.tile([0.0, 0.83, -1.66], 4)
FR_HIP_LIMIT = '<limit effort="20" lower="-0.802851455917" upper="0.802851455917" velocity="52.4" />'

MUTATIONS = {
    "limits_out_of_order": (FR_HIP_LIMIT, '<limit effort="20" lower="0.9" upper="0.8" velocity="52.4" />', "lower < upper"),
    "negative_effort": (FR_HIP_LIMIT, '<limit effort="-20" lower="-0.8" upper="0.8" velocity="52.4" />', "effort"),
    "negative_cylinder_length": (
        '<cylinder length="0.04" radius="0.046" />',
        '<cylinder length="-0.04" radius="0.046" />',
        "cylinder length",
    ),
    "zero_inertia": ('ixx="0.0169399350428"', 'ixx="0"', "positive-definite"),
    "tiny_mass": ('<mass value="4.714" />', '<mass value="1e-30" />', "mass"),
    "huge_axis": ('<axis xyz="1 0 0" />', '<axis xyz="1e308 1e308 0" />', "unit vector"),
    "self_loop": ('<child link="FR_hip" />', '<child link="trunk" />', "differ"),
    "zero_foot_radius": ('<sphere radius="0.02" />', '<sphere radius="0" />', "sphere radius"),
}


@pytest.fixture(params=sorted(MUTATIONS))
def mutated_model(request, tmp_path):
    old, new, message = MUTATIONS[request.param]
    text = MODEL.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / f"{request.param}.urdf"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return str(path), message


def test_mutated_model_file_raises_value_error_from_the_env(mutated_model):
    path, message = mutated_model
    with pytest.raises(ValueError, match=message):
        a1posture.A1PostureEnv(model_path=path)


def test_mutated_model_file_raises_value_error_from_the_simulator(mutated_model):
    path, message = mutated_model
    with pytest.raises(ValueError, match=message):
        a1posture.Simulator(model_path=path)


@pytest.mark.parametrize("height", [1e39, -1.0, 0.0, float("nan")])
@pytest.mark.parametrize("joint_model", ["impulse", "multibody"])
def test_reset_base_height_outside_the_range_raises_and_changes_nothing(height, joint_model):
    sim = a1posture.Simulator(joint_model=joint_model, num_threads=1)
    before = sim.state()
    with pytest.raises(ValueError, match="base_height"):
        sim.reset(base_height=height)
    after = sim.state()
    for key in before:
        np.testing.assert_array_equal(before[key], after[key])


@pytest.mark.parametrize("joint_model", ["impulse", "multibody"])
def test_reset_joint_positions_outside_the_limits_raise_naming_the_joint(joint_model):
    sim = a1posture.Simulator(joint_model=joint_model, num_threads=1)
    with pytest.raises(ValueError, match=r"joint_pos\[0\] \(FR_hip_joint\).*got 100"):
        sim.reset(joint_pos=np.full(12, 100.0))
    s = sim.reset(joint_pos=STAND)
    assert all(np.isfinite(v).all() for v in s.values() if v.dtype.kind == "f")


def test_simulator_step_clips_targets_to_the_joint_range():
    sim = a1posture.Simulator(num_threads=1)
    sim.reset()
    far = STAND.copy()
    far[1] = 50.0  # FR thigh, upper limit 4.189
    s = sim.step(far)
    # The reported torque comes from the clipped target, so it equals one from the limit.
    clipped = STAND.copy()
    clipped[1] = 4.18879020479
    ref = a1posture.Simulator(num_threads=1)
    ref.reset()
    r = ref.step(clipped)
    np.testing.assert_array_equal(s["joint_pos"], r["joint_pos"])
    np.testing.assert_array_equal(s["joint_torque"], r["joint_torque"])


# MuJoCo's worst thigh overshoot in rad under targets jumping between the joint limits every
# 10 control steps (benchmarks/limit_overshoot.py --hold 10, rigid fidelity setting with the
# physics default's rotor inertia and torque-speed curve, MuJoCo 4.2.0, 2026-12-25;
# docs/robustness.md).
MUJOCO_THIGH_OVERSHOOT_HOLD_10 = 0.0585


def test_thigh_overshoot_under_bang_bang_targets_at_hold_10_stays_below_mujoco_thigh():
    lower, upper = np.array(_native.JOINT_LOWER), np.array(_native.JOINT_UPPER)
    hold, steps = 10, 500
    sim = a1posture.Simulator(num_threads=1)
    sim.reset(0.32, STAND)
    worst = 0.0
    for k in range(steps):
        q = sim.step(upper if (k // hold) % 2 == 0 else lower)["joint_pos"][0]
        worst = max(worst, float(np.maximum(q - upper, lower - q)[1::3].max()))
    assert worst < MUJOCO_THIGH_OVERSHOOT_HOLD_10, worst


def test_a_bang_bang_residual_from_a_noisy_start_stays_within_its_joint_limits():
    """The fuzz case that once went 0.74 rad past a limit: the residual at its full scale,
    every action +-1 redrawn each step, from starts 0.3 rad off the pose; within 0.05 rad."""
    lower, upper = np.array(_native.JOINT_LOWER), np.array(_native.JOINT_UPPER)
    env = a1posture.A1PostureEnv(residual=True, action_scale=1.0, reset_noise_scale=0.3, max_tilt=3.14)
    worst = 0.0
    for seed in range(40):  # seed 18 went 0.061 rad past a calf limit with rapier's own limit rows
        _, info = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        for _ in range(250):
            _, _, term, trunc, info = env.step(rng.choice([-1.0, 1.0], size=12).astype(np.float32))
            q = env.sensors()["q"] - np.asarray(info["encoder_bias"])  # the joint angle itself
            worst = max(worst, float(np.maximum(q - upper, lower - q).max()))
            if term or trunc:
                break
    assert worst < 0.05, worst


def _thigh_trajectory_ours(targets: list[float], steps: int) -> list[float]:
    sim = a1posture.Simulator(num_threads=1, gravity=0.0)
    sim.reset(base_height=1.0)
    out = []
    for t in targets:
        q = STAND.copy()
        q[1] = t
        for _ in range(steps):
            s = sim.step(q)
        out.append(float(s["joint_pos"][0, 1]))
    return out


def test_impulse_thigh_reaches_3_6_and_4_0_rad_like_mujoco():
    mujoco = pytest.importorskip("mujoco")
    common = import_script("benchmarks", "common")
    model = common.build_mujoco_model(**common.MUJOCO_CONTACT["rigid"])
    model.opt.gravity[:] = 0.0
    data = mujoco.MjData(model)
    common.mujoco_reset(model, data)
    data.qpos[2] = 1.0
    mujoco.mj_forward(model, data)
    substeps = round(common.CONTROL_DT / model.opt.timestep)
    targets, steps = [3.6, 4.0, 0.83, 4.0], 75
    theirs = []
    for t in targets:
        q = STAND.copy()
        q[1] = t
        data.ctrl[:] = q
        for _ in range(steps * substeps):
            mujoco.mj_step(model, data)
        theirs.append(float(data.qpos[7 + 1]))
    ours = _thigh_trajectory_ours(targets, steps)
    np.testing.assert_allclose(ours, theirs, atol=0.03)
    np.testing.assert_allclose(ours, targets, atol=0.03)


@pytest.mark.parametrize("size", [dict(width=2**40, height=2**40), dict(width=2**40), dict(height=-5), dict(width=-1)])
def test_render_sizes_outside_the_range_raise_value_error_before_allocating(size):
    env = a1posture.A1PostureEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="width|height"):
        env.frame(**size)


def test_render_width_setting_too_large_raises_value_error():
    # Refused when the env is built, or at the latest when it renders.
    with pytest.raises(ValueError, match="width"):
        env = a1posture.A1PostureEnv(render_mode="rgb_array", render_width=2**40)
        env.reset(seed=0)
        env.render()


def test_project_exception_derives_from_exception_and_is_exported():
    assert issubclass(a1posture.A1PostureError, Exception)
    assert a1posture.A1PostureError is _native.A1PostureError
    assert "A1PostureError" in a1posture.__all__


def test_integer_arguments_out_of_range_raise_value_error_with_short_numbers():
    from a1posture.vector import A1PostureVectorEnv

    sim = a1posture.Simulator(num_envs=2, num_threads=1)
    with pytest.raises(ValueError, match=r"env: expected an integer in \[0, 1\], got -1"):
        sim.link_poses(-1)
    with pytest.raises(ValueError, match="num_threads"):
        a1posture.Simulator(num_threads=-1)
    vec = A1PostureVectorEnv(num_envs=2, num_threads=1)
    vec.reset(seed=0)
    for call in (lambda: vec.frame(-1), lambda: vec._native.link_poses(5), lambda: vec._native.reset_one(-1, None)):
        with pytest.raises(ValueError, match=r"index: expected an integer in \[0, 1\]"):
            call()
    with pytest.raises(ValueError, match=r"seed: expected an integer in \[0, 1.84467e19\], got 1.84467e19"):
        vec._native.reset(2**64)
    with pytest.raises(ValueError, match="got an integer of 997 bits"):
        vec._native.reset(10**300)
    with pytest.raises(ValueError, match="num_threads"):
        _native.NativeVecEnv(MODEL.read_text(), 2, -1)
    with pytest.raises(TypeError, match="index"):
        vec._native.link_poses(1.5)
    env = a1posture.A1PostureEnv()
    with pytest.raises(ValueError, match="seed"):
        env._native.reset(2**64)


def test_rust_panic_arrives_as_the_project_exception_not_panic_exception():
    with pytest.raises(a1posture.A1PostureError, match="internal error: boom"):
        _native._panic("boom")
    try:
        _native._panic("caught")
    except Exception as exc:  # a PanicException (BaseException) would escape this
        assert type(exc).__name__ == "A1PostureError"


# Settings: each range keeps the physics meaningful and a call's cost bounded, and is checked
# before anything is built.


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status")
def test_a_hundred_million_step_episode_resets_without_precomputing_its_commands():
    env = a1posture.A1PostureEnv(max_episode_steps=100_000_000)
    rss_kib = import_script("benchmarks", "common").rss_kib
    before = rss_kib()
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.zeros(12, np.float32))
    assert (rss_kib() - before) / 1024.0 < 50.0
    with pytest.raises(ValueError, match=r"max_episode_steps: expected an integer in \[0, 100000000\], got 1000000000"):
        a1posture.A1PostureEnv(max_episode_steps=10**9)


def test_physics_steps_per_control_step_are_bounded_before_building():
    with pytest.raises(ValueError, match=r"physics_dt: expected at most 4096 solver substeps per control step"):
        a1posture.A1PostureEnv(physics_dt=1e-9)
    with pytest.raises(ValueError, match="physics_dt"):
        a1posture.Simulator(num_threads=1, physics_dt=1e-9)


def test_a_huge_simulator_control_dt_is_refused_instead_of_hanging():
    with pytest.raises(ValueError, match=r"control_dt: expected a finite number in \[0.001, 0.2\], got 1.000e18"):
        a1posture.Simulator(num_envs=1, num_threads=1, control_dt=1e18)


@pytest.mark.parametrize(
    "name,value",
    [
        ("reset_noise_scale", 1e308),  # panicked in the noise draw
        ("w_torque", 1e308),  # a reward of -inf every step
        ("joint_limit_margin", 5e-324),  # -inf rewards
        ("gravity", 1e39),  # beyond float32: a frozen robot
        ("gravity", 1e4),  # a fall that never ended
        ("kp", 1e39),
        ("contact_frequency", 1e-300),
    ],
)
def test_settings_that_broke_the_physics_or_the_reward_are_refused_naming_their_range(name, value):
    with pytest.raises(ValueError, match=rf"^{name}: expected .*, got ") as err:
        a1posture.A1PostureEnv(**{name: value})
    assert len(str(err.value)) < 200, "numbers are printed short"


def test_a_fall_under_the_strongest_gravity_terminates_with_finite_outputs():
    env = a1posture.A1PostureEnv(gravity=100.0, residual=False)
    env.reset(seed=0)
    terminated = False
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(np.ones(12, np.float32))
        assert np.isfinite(obs).all() and np.isfinite(reward)
        if terminated:
            break
    assert terminated, "a runaway fall must end the episode"


def test_a_failed_set_command_schedule_keeps_the_pending_autoreset():
    from a1posture.vector import A1PostureVectorEnv

    envs = [A1PostureVectorEnv(num_envs=2, num_threads=1, max_episode_steps=3) for _ in range(2)]
    actions = np.zeros((2, 12))
    for vec in envs:
        vec.reset(seed=4)
        for _ in range(3):
            _, _, _, truncated, _ = vec.step(actions)
        assert truncated.all()
    vec, reference = envs
    from a1posture.kinematics import nominal_posture

    schedule = np.tile(nominal_posture(), (5, 1))
    with pytest.raises(ValueError, match="index"):
        vec.set_command_schedule(-1, schedule)
    with pytest.raises(ValueError, match="index"):
        vec.set_command_schedule(2, schedule)
    with pytest.raises(ValueError, match="command_schedule"):
        vec.set_command_schedule(0, np.full((5, 4), np.nan))
    # Both envs still reset on their next step, exactly as in the env without the failed calls.
    obs, reward, terminated, truncated, _ = vec.step(actions)
    ref_obs, ref_reward, _, _, _ = reference.step(actions)
    assert not (terminated | truncated).any()
    np.testing.assert_array_equal(obs, ref_obs)
    np.testing.assert_array_equal(reward, ref_reward)


CTRL_C_LOOP = """
import numpy as np
from a1posture.vector import A1PostureVectorEnv
vec = A1PostureVectorEnv(num_envs=64, num_threads=1)
vec.reset(seed=0)
print("ready", flush=True)
try:
    while True:
        vec.step(np.zeros((64, 12)))
except KeyboardInterrupt:
    print("interrupted", flush=True)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT")
def test_ctrl_c_stops_a_stepping_loop():
    # Each native call releases the GIL and is bounded (the settings' ranges), so Python
    # sees the signal at the next call.
    proc = subprocess.Popen([sys.executable, "-c", CTRL_C_LOOP], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert "interrupted" in out


def test_the_env_joint_speed_benchmark_reads_the_clean_joint_rates_under_bang_bang_actions():
    """benchmarks/joint_speeds_env.py: two seeds of 40 steps; one sample per step, every rate
    within the observation's bound, and bang-bang actions drive the thighs near their limit."""
    bench = import_script("benchmarks", "joint_speeds_env")
    r = bench.ratios(2, 40, {})
    assert r.shape == (80, 12) and np.isfinite(r).all() and (r >= 0).all()
    assert r.max() <= 3.0 + 1e-6
    rows = bench.summary(r)
    assert rows["thigh"]["samples"] == 320 and rows["thigh"]["max"] > 0.5
    assert bench.parse_settings(["kd=0", "torque_speed_curve=false", "joint_model=impulse"]) == {
        "kd": 0.0, "torque_speed_curve": False, "joint_model": "impulse"}
