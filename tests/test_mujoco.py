"""The A1 in MuJoCo (a1posture.mujoco): its sensor record, its conditions, its fidelity against
the rapier env on F1-F3, and the evaluation set run in it."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from a1posture import fidelity as F
from a1posture.kinematics import nominal_posture

mujoco = pytest.importorskip("mujoco", reason="the mujoco extra is not installed (pip install 'mujoco>=3.1')")

from a1posture.mujoco import (  # noqa: E402
    CONTACT,
    PHYSICS_DT,
    SENSOR_KEYS,
    Conditions,
    MujocoWorld,
    load_mujoco,
)

DATA = Path(__file__).resolve().parent / "data"
ROOT = Path(__file__).resolve().parents[1]
STAND = np.tile([0.0, 0.83, -1.66], 4)


@pytest.fixture(scope="module")
def world():
    return MujocoWorld()


def replay(world, ref):
    """The reference's joint targets at its gains from its start state, in `world`."""
    world.reset(0, posture=(0.0, 0.0, 0.0, float(ref["base_height"])), joint_pos=ref["start_joint_pos"])
    pos, quat = [], []
    for target in ref["joint_targets"].astype(np.float64):
        world.step(target, float(ref["kp"]), float(ref["kd"]))
        truth = world.truth()
        pos.append(truth["base_pos"])
        quat.append(truth["base_quat"])
    return {"base_pos": np.array(pos), "base_quat": np.array(quat)}


@pytest.mark.parametrize("name", ["f1", "f2", "f3"])
def test_world_fed_the_rapier_targets_is_within_every_fidelity_tolerance_of_the_rapier_env(world, name):
    """The fidelity scenarios' joint targets, fed to the default rapier simulator and to the
    MuJoCo world: the two trajectories are within WORKLOAD.md's tolerances of each other, and
    the world is within them of the converged MuJoCo reference (dt 0.0005)."""
    ref = F.load_reference(DATA / f"mujoco_{name}.npz")
    ours = replay(world, ref)
    rapier = F.replay(ref)
    against_rapier = F.compare(ours, {**rapier, "control_dt": ref["control_dt"]})
    assert against_rapier.within(), f"{name} MuJoCo world vs rapier: {against_rapier}"
    against_reference = F.compare(ours, ref)
    assert against_reference.within(), f"{name} MuJoCo world vs its converged reference: {against_reference}"


def test_the_world_runs_the_reference_contact_setting_at_its_physics_step(world):
    m = world.model
    assert m.opt.timestep == PHYSICS_DT == 0.0025
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.impratio == CONTACT["impratio"] == 100.0
    assert m.opt.noslip_iterations == 20
    np.testing.assert_allclose(m.geom_solref, np.tile([0.005, 1.0], (m.ngeom, 1)))
    assert world.substeps == 8
    np.testing.assert_allclose(world.torque_limits, np.tile([20.0, 55.0, 55.0], 4))


def test_sensor_record_has_exactly_the_declared_keys_shapes_and_frames(world):
    s = world.reset(3)
    assert tuple(s) == SENSOR_KEYS
    shapes = {"imu_quat": (4,), "gyro": (3,), "accel": (3,), "q": (12,), "dq": (12,), "foot_contact": (4,)}
    for k, shape in shapes.items():
        assert s[k].shape == shape, k
    assert s["foot_contact"].dtype == bool
    for _ in range(50):
        s = world.step(world.truth()["joint_pos"] * 0 + STAND)
    truth = world.truth()
    np.testing.assert_allclose(np.linalg.norm(s["imu_quat"]), 1.0, atol=1e-12)
    np.testing.assert_allclose(s["imu_quat"], truth["base_quat"])
    np.testing.assert_allclose(s["gyro"], truth["base_ang_vel"], atol=1e-9)  # trunk frame
    np.testing.assert_allclose(s["q"], truth["joint_pos"])
    # Standing still: the specific force is gravity's reaction, +9.81 along the world's up,
    # seen in the trunk frame.
    w, x, y, z = truth["base_quat"]
    up_in_trunk = np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])
    np.testing.assert_allclose(s["accel"], 9.81 * up_in_trunk, atol=0.3)
    assert s["foot_contact"].all()
    assert 0.26 < truth["base_pos"][2] < 0.29


def test_conditions_change_the_robot_as_the_rapier_env_does(world):
    m = world.model
    nominal = float(np.sum(m.body_mass))
    world.reset(0, Conditions(payload_mass=3.0, payload_position=(0.05, -0.05, 0.057), friction=0.4,
                              torque_limit_scale=0.5, joint_friction=0.1))
    assert np.sum(m.body_mass) == pytest.approx(nominal + 3.0)
    assert (m.geom_friction[:, 0] == 0.4).all()
    np.testing.assert_allclose(m.actuator_forcerange[:, 1], 0.5 * np.tile([20.0, 55.0, 55.0], 4))
    np.testing.assert_allclose(m.dof_frictionloss[6:], 0.1)
    world.reset(0)
    assert np.sum(m.body_mass) == pytest.approx(nominal)
    assert (m.geom_friction[:, 0] == 1.0).all()


def test_encoder_bias_shifts_the_measured_angle_and_the_pd_holds_the_measured_angle(world):
    bias = np.full(12, 0.01)
    s = world.reset(0, Conditions(encoder_bias=bias))
    np.testing.assert_allclose(s["q"] - world.truth()["joint_pos"], bias)
    for _ in range(25):
        world.step(STAND)
    np.testing.assert_allclose(world.data.ctrl, STAND - bias)


def test_latency_delays_the_targets_by_whole_physics_steps(world):
    for latency, steps in ((0.0, 0), (0.005, 2), (0.01, 4), (0.03, 12)):
        world.reset(0, Conditions(latency=latency))
        start = world.data.ctrl.copy()
        target = STAND + 0.05
        world.step(target)
        if steps >= world.substeps:
            np.testing.assert_array_equal(world.data.ctrl, start)
            world.step(target)
        np.testing.assert_allclose(world.data.ctrl, target)
        assert world._latency_steps == steps


def test_push_kicks_the_whole_robot(world):
    world.reset(0)
    for _ in range(10):
        world.step(STAND)
    before = world.truth()["base_lin_vel"]
    world.push([0.5, 0.0, 0.0])
    world.step(STAND)
    assert world.truth()["base_lin_vel"][0] - before[0] > 0.2


def test_drawn_pushes_come_at_their_interval(world):
    world.reset(5, Conditions(push_velocity=(0.5, 0.5), push_interval=(0.2, 0.2)))
    speeds = []
    for _ in range(30):
        world.step(STAND)
        speeds.append(np.linalg.norm(world.truth()["base_lin_vel"][:2]))
    assert max(speeds) > 0.2


def test_sensor_noise_stays_within_its_scale(world):
    c = Conditions(noise_gyro=0.2, noise_q=0.01, noise_dq=1.5, noise_tilt=0.05, noise_yaw=0.01)
    world.reset(1, c)
    for _ in range(20):
        s = world.step(STAND)
        truth = world.truth()
        assert np.abs(s["q"] - truth["joint_pos"]).max() <= 0.01
        assert np.abs(s["gyro"] - truth["base_ang_vel"]).max() <= 0.2 + 1e-9
        assert 0 < np.abs(s["dq"] - truth["joint_vel"]).max() <= 1.5
        angle = 2 * np.arccos(min(1.0, abs(float(np.dot(s["imu_quat"], truth["base_quat"])))))
        assert angle <= np.sqrt(2 * 0.05**2 + 0.01**2) + 1e-9


def test_bad_input_is_a_clear_error(world):
    with pytest.raises(ValueError, match="joint_targets: expected shape"):
        world.step(np.zeros(11))
    with pytest.raises(ValueError, match="joint_targets: expected finite"):
        world.step(np.full(12, np.nan))
    with pytest.raises(ValueError, match="seed"):
        world.reset(-1)
    with pytest.raises(ValueError, match="control_dt"):
        MujocoWorld(control_dt=0.021)
    with pytest.raises(ValueError, match="noise_distribution"):
        world.reset(0, Conditions(noise_distribution="laplace"))
    with pytest.raises(ValueError, match="link_mass_scale"):
        world.reset(0, Conditions(link_mass_scale=np.ones(3)))


def test_missing_mujoco_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ImportError, match="'mujoco' extra"):
        load_mujoco()


def test_conditions_from_a_rapier_episode_take_its_draws():
    from a1posture import A1PostureEnv

    env = A1PostureEnv(residual=True, randomize="robust")
    env.reset(seed=7)
    params = env.episode_parameters()
    c = Conditions.from_episode(params, env.config)
    assert c.friction == pytest.approx(float(np.asarray(params["friction"]).reshape(-1)[0]))
    assert c.payload_mass == pytest.approx(float(np.asarray(params["payload_mass"]).reshape(-1)[0]))
    np.testing.assert_allclose(c.encoder_bias, np.asarray(params["encoder_bias"]))
    np.testing.assert_allclose(c.gain_scale, np.asarray(params["gain_scale"]))
    assert c.noise_q == env.config["noise_joint_pos"] and c.push_velocity == (0.0, 0.5)
    assert Conditions.from_episode(params, env.config, pushes=False).push_velocity == (0.0, 0.0)


class Recording:
    """A controller that records the joint targets of the one it wraps."""

    def __init__(self, inner):
        self.inner, self.targets = inner, []

    def reset(self, sensors, command):
        self.targets = []
        return self.inner.reset(sensors, command)

    def step(self, sensors, command):
        t = np.asarray(self.inner.step(sensors, command), dtype=np.float64)
        self.targets.append(t.copy())
        return t

    def __getattr__(self, name):
        return getattr(self.inner, name)


@pytest.mark.parametrize("policy", ["baseline", "feedback", "residual_ppo"])
def test_the_controller_in_mujoco_gives_the_targets_of_a_second_implementation_checked_against_the_env(world, policy):
    """`a1posture.Controller` (the core's controller) drives the MuJoCo world on an evaluation
    episode; the numpy controller of tests/_mirror.py, whose map is checked against the rapier
    env's `info["joint_targets"]` every step, driven beside it on the same world state, gives
    the same joint targets every step (float rounding); the residual stands and beats the IK."""
    from _mirror import MirrorController
    from a1posture import Controller, evaluation
    from a1posture.mujoco_evaluation import command_streams, evaluate_mujoco, run_episode
    from a1posture.onnx_export import resolved_env_kwargs
    from a1posture.policies import FeedbackController, load_policy

    source = {"baseline": "baseline", "feedback": FeedbackController.default(),
              "residual_ppo": load_policy(ROOT / "training" / "checkpoints" / "residual_ppo")}[policy]
    kwargs = evaluation.deployment_kwargs(getattr(source, "env_kwargs", {"residual": True}))
    ctrl = Recording(Controller.from_policy(source, **kwargs))
    mirror = Recording(MirrorController.from_policy(source, **kwargs))
    schedules = {"combined": evaluation.named_scenarios()["combined"][:200]}
    stream = command_streams(kwargs, schedules, 0)[0]
    config = resolved_env_kwargs(kwargs)
    limits = {k: float(config[k]) for k in ("max_tilt", "min_base_height", "max_base_speed")}
    a, ta = run_episode(world, ctrl, stream, Conditions(), 0, limits)
    b, tb = run_episode(world, mirror, stream, Conditions(), 0, limits)
    assert a.steps == b.steps == 200 and not a.fell
    assert mirror.max_target_error < 1e-6
    np.testing.assert_allclose(np.array(ctrl.targets), np.array(mirror.targets), rtol=0, atol=1e-6)
    np.testing.assert_allclose(ta["posture"], tb["posture"], rtol=0, atol=1e-5)
    np.testing.assert_allclose(ta["command"], tb["command"], rtol=0, atol=1e-9)
    if policy == "residual_ppo":
        two = {k: v for k, v in evaluation.evaluation_set(2).items() if k in ("combined", "random_12345")}
        res, _, report = evaluate_mujoco(source, kwargs, two, world=world)
        base, _, base_report = evaluate_mujoco(None, {"residual": True}, two, world=world)
        assert report["max_target_error"] is None and report["incomplete"] == []
        assert base_report["height_estimate_rms_mm"] < 5.0
        assert not any(m.fell for m in res + base)
        r, bs = evaluation.summarize(res), evaluation.summarize(base)
        assert r["rms_height_mm"] < 0.6 * bs["rms_height_mm"]
        assert r["rms_orientation_deg"] < bs["rms_orientation_deg"]


def test_baseline_in_mujoco_meets_the_rapier_baseline_on_a_hold():
    """The IK controller holding the nominal posture: the PD sag is the same physics in both
    engines, so the height error agrees to a few mm."""
    from a1posture import evaluation
    from a1posture.mujoco_evaluation import evaluate_mujoco

    schedules = {"hold": evaluation.named_scenarios()["hold"][:150]}
    kwargs = {"residual": True}
    rapier, _ = evaluation.evaluate(None, kwargs, schedules)
    ours, _, _ = evaluate_mujoco(None, kwargs, schedules)
    assert abs(rapier[0].rms_height_mm - ours[0].rms_height_mm) < 3.0
    assert nominal_posture()[3] > 0.2


def test_onnx_file_runs_in_mujoco_with_the_targets_of_its_checkpoint(world):
    """The exported model and its metadata alone drive the MuJoCo world: the same episode as
    the checkpoint it was exported from, to the ONNX graph's rounding."""
    pytest.importorskip("onnxruntime", reason="the onnx extra is not installed")
    from a1posture import Controller, evaluation
    from a1posture.mujoco_evaluation import command_streams, run_episode
    from a1posture.onnx_export import resolved_env_kwargs

    path = ROOT / "training" / "checkpoints" / "residual_ppo"
    onnx_ctrl = Recording(Controller.from_onnx(path / "policy.onnx"))
    ctrl = Recording(Controller.from_policy(path))
    same = [json.dumps(resolved_env_kwargs(c.env_kwargs), sort_keys=True) for c in (onnx_ctrl, ctrl)]
    assert same[0] == same[1]
    schedules = {"steps": evaluation.named_scenarios()["steps"][:120]}
    stream = command_streams(ctrl.env_kwargs, schedules, 0)[0]
    config = resolved_env_kwargs(ctrl.env_kwargs)
    limits = {k: float(config[k]) for k in ("max_tilt", "min_base_height", "max_base_speed")}
    a, ta = run_episode(world, onnx_ctrl, stream, Conditions(), 0, limits)
    b, tb = run_episode(world, ctrl, stream, Conditions(), 0, limits)
    assert a.steps == b.steps == 120
    np.testing.assert_allclose(np.array(onnx_ctrl.targets), np.array(ctrl.targets), rtol=0, atol=1e-5)
    np.testing.assert_allclose(ta["posture"], tb["posture"], atol=1e-4)


def test_evaluate_cli_puts_the_engines_side_by_side(tmp_path, capsys):
    from _scripts import import_script

    evaluate = import_script("training", "evaluate")
    args = ["--engine", "rapier", "mujoco", "--policy", "baseline", "--episodes", "0",
            "--json", str(tmp_path / "e.json"), "--plot", str(tmp_path / "e.png")]
    assert evaluate.main(args) == 0
    out = capsys.readouterr().out
    assert "== condition nominal: the policy's env kwargs; engine MuJoCo" in out
    assert "engines side by side" in out and "RMS orient° rapier / MuJoCo" in out


    report = json.loads((tmp_path / "e.json").read_text())
    assert report["nominal [MuJoCo]"]["IK baseline"]["engine"] == "mujoco"
    assert len(report["nominal [rapier]"]["IK baseline"]["episodes"]) == 9
    with pytest.raises(SystemExit):
        evaluate.main(["--engine", "mujoco", "--video", str(tmp_path / "v.gif")])


def test_joint_speed_benchmark_counts_the_samples_and_passive_damping_slows_the_calves():
    """benchmarks/joint_speeds_mujoco.py: one robot, 100 limit-to-limit steps; its summary is
    the samples' own statistics, and the Menagerie passive damping lowers the calves' peak."""
    from _scripts import import_script

    bench = import_script("benchmarks", "joint_speeds_mujoco")
    bare = bench.ratios(100, 1, 0.0, 0.0)
    damped = bench.ratios(100, 1, 2.0, 0.2)
    assert bare.shape == damped.shape == (100, 12) and np.isfinite(bare).all()
    rows = bench.summary(bare)
    calves = bare[:, 2::3].ravel()
    assert rows["calf"]["max"] == pytest.approx(calves.max())
    assert rows["calf"]["above_1_1"] == int((calves > 1.1).sum()) and rows["calf"]["samples"] == 400
    # The bang-bang targets drive the motors to their speed limits: the peaks are near 1.
    assert 0.8 < rows["thigh"]["max"] < 2.0
    assert bench.summary(damped)["calf"]["max"] < rows["calf"]["max"]
