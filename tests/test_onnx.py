"""ONNX export: ONNX Runtime gives the numpy inference's actions, and the metadata is the env's."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import a1posture  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
from a1posture import _native, onnx_export, spec
from a1posture.kinematics import posture_ik, project
from a1posture.policies import TrainedPolicy, load_policy

onnx = pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "training" / "checkpoints" / "residual_ppo"
TOLERANCE = 1e-5

# name: hidden sizes, activations (one per layer, the output layer's last), normalisation,
# squash, env settings
CASES = {
    "ppo_tanh_joint_residual": ([64, 64], ["Tanh", "Tanh", "Identity"], True, False,
                                {"residual": True, "action_scale": 0.3}),
    "sac_relu_posture_head": ([256, 256], ["ReLU", "ReLU", "Identity"], True, True,
                              {"residual": True, "action_head": "posture", "action_filter": 0.5}),
    "elu_absolute_unnormalised": ([128], ["ELU", "Identity"], False, False, {"residual": False}),
    "leaky_silu_deep_squashed": ([64, 32, 16], ["LeakyReLU", "SiLU", "Tanh", "Identity"], False, True,
                                 {"residual": True, "action_head": "posture"}),
    "silu_tanh_output_absolute": ([48], ["SiLU", "Tanh"], True, False,
                                  {"residual": False, "action_scale": 0.5, "action_filter": 0.2}),
    "linear_only": ([], ["Identity"], True, False, {"residual": True}),
    "tanh_integrating_posture_head": ([64, 64], ["Tanh", "Tanh", "Identity"], True, False,
                                      {"residual": True, "action_head": "posture", "action_filter": 0.5,
                                       "posture_integral": 0.1}),
}


def random_policy(name: str, seed: int = 0) -> TrainedPolicy:
    """A TrainedPolicy of CASES[name] with random weights; the output layer is scaled up so
    that some actions reach the clip."""
    hidden, acts, norm, squash, env_kwargs = CASES[name]
    rng = np.random.default_rng(seed)
    sizes = [_native.OBS_DIM, *hidden, _native.ACT_DIM + (4 if env_kwargs.get("action_head") == "posture" else 0)]
    layers = []
    for k, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        gain = 4.0 if k == len(sizes) - 2 else 1.0
        layers.append((gain * rng.normal(size=(n_out, n_in)) / np.sqrt(n_in), 0.1 * rng.normal(size=n_out), acts[k]))
    mean = var = None
    if norm:
        mean = rng.normal(scale=0.2, size=_native.OBS_DIM)
        var = rng.uniform(1e-4, 4.0, size=_native.OBS_DIM)
        var[:3] = 0.0  # a segment that never moved in training: sqrt(epsilon) divides it
    return TrainedPolicy(layers, env_kwargs, mean, var, clip_obs=5.0, squash=squash,
                         metadata={"name": name, "seed": seed})


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """name -> (policy, path of its export)."""
    out = tmp_path_factory.mktemp("onnx")
    return {name: (p := random_policy(name), p.to_onnx(out / f"{name}.onnx")) for name in CASES}


@pytest.mark.parametrize("name", list(CASES))
def test_onnx_runtime_matches_numpy(exported, name):
    policy, path = exported[name]
    obs = onnx_export.check_observations(policy, steps=400, random=3000, seed=1)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = onnx_export.run_onnx(session, obs)
    want = policy.predict(obs)[0]
    assert got.dtype == np.float32 and got.shape == want.shape == (len(obs), policy.layers[-1][0].shape[0])
    diff = np.abs(got.astype(np.float64) - want)
    print(f"{name}: max |ONNX Runtime - numpy| = {diff.max():.2e} over {len(obs)} observations")
    assert diff.max() <= TOLERANCE
    assert np.all(np.abs(got) <= 1.0)
    if not policy.squash:
        assert np.any(np.abs(want) == 1.0), "the case should reach the output clip"
    for n in (1, 7):  # the batch dimension is dynamic
        np.testing.assert_allclose(onnx_export.run_onnx(session, obs[:n]), want[:n], atol=TOLERANCE, rtol=0)


@pytest.mark.parametrize("name", list(CASES))
def test_onnx_checker_passes(exported, name):
    policy, path = exported[name]
    model = onnx.load(str(path))
    onnx.checker.check_model(model, full_check=True)
    assert model.opset_import[0].version == onnx_export.OPSET
    (inp,), (out,) = model.graph.input, model.graph.output
    assert inp.name == "observation" and out.name == "action"
    assert inp.type.tensor_type.elem_type == out.type.tensor_type.elem_type == onnx.TensorProto.FLOAT
    in_dims = [d.dim_param or d.dim_value for d in inp.type.tensor_type.shape.dim]
    out_dims = [d.dim_param or d.dim_value for d in out.type.tensor_type.shape.dim]
    assert in_dims == ["batch", _native.OBS_DIM]
    assert out_dims == ["batch", policy.layers[-1][0].shape[0]]


@pytest.mark.parametrize("name", list(CASES))
def test_metadata_round_trips_and_matches_the_env(exported, name):
    policy, path = exported[name]
    meta = onnx_export.load_onnx_metadata(path)
    assert meta == onnx_export.deployment_metadata(policy)
    assert tuple(meta) == onnx_export.METADATA_KEYS
    assert meta["format"] == onnx_export.ONNX_FORMAT

    env = gym.make("A1Posture-v0", **meta["env_kwargs"])
    raw = env.unwrapped
    assert meta["joint_names"] == list(_native.JOINT_NAMES)
    assert np.array_equal(meta["standing_pose"], _native.STANDING_POSE)
    assert np.array_equal(meta["joint_lower"], _native.JOINT_LOWER)
    assert np.array_equal(meta["joint_upper"], _native.JOINT_UPPER)
    assert meta["observation_dim"] == env.observation_space.shape[0] == _native.OBS_DIM
    layout = meta["observation_layout"]
    assert {s["name"]: s["size"] for s in layout} == raw.observation_structure
    assert [s["offset"] for s in layout] == list(np.cumsum([0] + [s["size"] for s in layout[:-1]]))
    assert layout[-1]["offset"] + layout[-1]["size"] == _native.OBS_DIM
    assert meta["action_dim"] == env.action_space.shape[0]
    assert sum(s["size"] for s in meta["action_layout"]) == meta["action_dim"]
    assert meta["control_dt"] == raw.dt and meta["control_rate_hz"] == pytest.approx(1.0 / raw.dt)

    # Complete: every setting, each the value the env was built with (its episode length is
    # gym.make's TimeLimit, not the env's own).
    assert set(spec.ENV_KWARGS) <= set(meta["env_kwargs"])
    config = {k: list(v) if isinstance(v, tuple) else v for k, v in raw.config.items()}
    assert {**meta["env_kwargs"], "max_episode_steps": 0} == config
    assert meta["env_kwargs_given"] == policy.env_kwargs
    assert meta["action_scale"] == raw.config["action_scale"]
    assert meta["action_filter"]["alpha"] == raw.config["action_filter"]
    assert meta["action_head"] == raw.config["action_head"]
    assert meta["pd_gains"] == {"kp": raw.config["kp"], "kd": raw.config["kd"]}
    assert meta["action_map"]["kind"] == ("residual" if raw.config["residual"] else "absolute")
    if meta["action_head"] == "posture":
        assert meta["posture_scale"] == {ax: raw.config[f"posture_scale_{ax}"] for ax in ("roll", "pitch", "yaw", "height")}
    else:
        assert meta["posture_scale"] is None

    norm = meta["normalization"]
    if policy.obs_mean is None:
        assert norm is None
    else:
        assert np.array_equal(norm["mean"], policy.obs_mean) and np.array_equal(norm["var"], policy.obs_var)
        assert (norm["clip_obs"], norm["epsilon"]) == (policy.clip_obs, policy.epsilon)
    assert meta["network"]["squash"] == policy.squash
    assert [layer["activation"] for layer in meta["network"]["layers"]] == [a for _, _, a in policy.layers]
    assert meta["policy_metadata"] == policy.metadata


def targets_from_metadata(meta: dict, command: np.ndarray, applied: np.ndarray) -> np.ndarray:
    """Joint targets of an applied action as the metadata's action map describes them."""
    stand, lower, upper = (np.array(meta[k]) for k in ("standing_pose", "joint_lower", "joint_upper"))
    joint = next(s for s in meta["action_layout"] if s["name"] == "joint")
    a = applied[joint["offset"]:joint["offset"] + joint["size"]]
    scale = meta["action_scale"]
    if meta["action_map"]["kind"] == "absolute":
        q = stand + scale * a * np.where(a >= 0, upper - stand, stand - lower)
    else:
        if meta["action_head"] == "posture":
            ps = np.array([meta["posture_scale"][ax] for ax in ("roll", "pitch", "yaw", "height")])
            command = project(*(command + ps * applied[:4]))[0]
        q = posture_ik(*command)[0] + scale * a
    return np.clip(q, lower, upper)


@pytest.mark.parametrize("name", ["sac_relu_posture_head", "silu_tanh_output_absolute", "ppo_tanh_joint_residual",
                                  "tanh_integrating_posture_head"])
def test_metadata_action_map_and_filter_give_the_env_joint_targets(exported, name):
    """The filter and action map in the metadata, applied by hand to the network's actions,
    give the env's joint targets and its prev_action observations."""
    policy, path = exported[name]
    meta = onnx_export.load_onnx_metadata(path)
    kw = dict(meta["env_kwargs"], action_filter=0.6)
    alpha = kw["action_filter"]
    rate = meta["action_filter"]["posture_integral"]
    assert rate == kw.get("posture_integral", 0.0)
    env = gym.make("A1Posture-v0", **kw)
    lay = {s["name"]: s for s in meta["observation_layout"]}
    segment = lambda obs, name: obs[lay[name]["offset"]:][:lay[name]["size"]].astype(np.float64)
    posture = meta["action_head"] == "posture"
    rng = np.random.default_rng(5)
    episodes, done = 0, True
    for _ in range(150):
        if done:
            obs, _ = env.reset(seed=3 + episodes)
            episodes += 1
            prev = segment(obs, "prev_action")
            applied = np.concatenate([segment(obs, "prev_posture_action"), prev] if posture else [prev])
            assert np.any(prev != 0) == (meta["action_map"]["kind"] == "absolute")
        action = onnx_export.run_onnx(path, obs)[0] * 0.5 + rng.normal(scale=0.5, size=meta["action_dim"])
        a = np.clip(action, -1.0, 1.0)
        filtered = alpha * applied + (1 - alpha) * a
        if posture and rate > 0:  # the integrating posture head
            filtered[:4] = np.clip(applied[:4] + rate * a[:4], -1.0, 1.0)
        applied = filtered
        command = segment(obs, "command")
        obs, _, terminated, truncated, info = env.step(action.astype(np.float32))
        done = terminated or truncated
        np.testing.assert_allclose(info["joint_targets"], targets_from_metadata(meta, command, applied), atol=1e-5)
        np.testing.assert_allclose(segment(obs, "prev_action"), applied[-12:], atol=1e-6)
        np.testing.assert_allclose(segment(obs, "prev_posture_action"), applied[:4] if posture else 0.0, atol=1e-6)


def test_export_cli(tmp_path):
    policy = random_policy("sac_relu_posture_head")
    policy.save(tmp_path / "ckpt")
    cmd = [sys.executable, str(ROOT / "training" / "export_onnx.py"), str(tmp_path / "ckpt"),
           "--steps", "50", "--random", "200"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "max |difference|" in run.stdout
    assert onnx_export.load_onnx_metadata(tmp_path / "ckpt" / "policy.onnx")["env_kwargs_given"] == policy.env_kwargs
    out = tmp_path / "deploy" / "a1.onnx"
    run = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and out.is_file(), run.stderr
    run = subprocess.run([sys.executable, str(ROOT / "training" / "export_onnx.py"), str(tmp_path / "none")],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode != 0 and "expected a checkpoint directory with policy.json" in run.stderr


def test_load_onnx_metadata_rejects_other_models(tmp_path):
    from onnx import TensorProto, helper

    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, [1])
    graph = helper.make_graph([helper.make_node("Identity", ["x"], ["y"])], "g", [x],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1])])
    (tmp_path / "other.onnx").write_bytes(helper.make_model(graph).SerializeToString())
    with pytest.raises(ValueError, match="expected metadata format 'a1posture-onnx/1', got None"):
        onnx_export.load_onnx_metadata(tmp_path / "other.onnx")


@pytest.mark.skipif(not (SHIPPED / "policy.onnx").is_file(), reason="no exported shipped policy")
def test_shipped_onnx_matches_the_checkpoint():
    policy = load_policy(SHIPPED)
    meta = onnx_export.load_onnx_metadata(SHIPPED / "policy.onnx")
    assert meta == onnx_export.deployment_metadata(policy)
    obs = onnx_export.check_observations(policy, steps=1000, random=3000, seed=2)
    assert onnx_export.max_difference(SHIPPED / "policy.onnx", policy, obs) <= TOLERANCE


def _run_deployment_doc(onnx_file: Path, tmp_path: Path, monkeypatch) -> dict:
    text = (ROOT / "docs" / "deployment.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 1
    target = tmp_path / "training" / "checkpoints" / "residual_ppo" / "policy.onnx"
    target.parent.mkdir(parents=True)
    target.write_bytes(onnx_file.read_bytes())
    monkeypatch.chdir(tmp_path)
    scope = {"__name__": "deployment_doc"}
    exec(compile(blocks[0], "docs/deployment.md", "exec"), scope)
    return scope


@pytest.mark.parametrize("name", ["sac_relu_posture_head", "silu_tanh_output_absolute", "ppo_tanh_joint_residual",
                                  "tanh_integrating_posture_head"])
def test_deployment_doc_runs(exported, name, tmp_path, monkeypatch):
    """docs/deployment.md's loop, from the ONNX file alone, on an export of every action head,
    filter and integrator: targets within 1e-6 rad and observations within 1e-5 of the env's."""
    _run_deployment_doc(exported[name][1], tmp_path, monkeypatch)


@pytest.mark.parametrize("name", ["residual_ppo", "residual_ppo_nominal", "scratch_ppo"])
def test_deployment_doc_runs_each_shipped_policy(name, tmp_path, monkeypatch):
    """The same loop, 500 steps, on each shipped policy's export."""
    onnx_file = ROOT / "training" / "checkpoints" / name / "policy.onnx"
    if not onnx_file.is_file():
        pytest.skip(f"no export of {name}")
    scope = _run_deployment_doc(onnx_file, tmp_path, monkeypatch)
    assert scope["k"] == 499 and not scope["terminated"], "500 steps without a fall"
