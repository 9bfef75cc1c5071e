"""ONNX export of trained policies, with the metadata a deployment needs.

    from a1posture.onnx_export import export_onnx, load_onnx_metadata
    export_onnx(load_policy("training/checkpoints/residual_ppo"), "policy.onnx")
    meta = load_onnx_metadata("policy.onnx")   # joint order, action map, filter, rates, ...

The graph is built from the numpy weights of a `TrainedPolicy` with the `onnx` helper API
(no torch): input `observation` float32 (N, OBS_DIM), the observation normalisation of
training (Sub of the mean, Div by sqrt(var + epsilon), Clip), one Gemm and activation per
layer, the tanh squash of SAC policies, and a Clip to [-1, 1]; output `action` float32
(N, action_dim), the same action as `TrainedPolicy.predict`. Everything that turns that action into joint
targets, and the observation into what the network expects, is in the model's
`metadata_props`, one JSON value per key (`METADATA_KEYS`); docs/deployment.md describes them.

`onnx` (and `onnxruntime`, to run the graph) are the `onnx` extra; `deployment_metadata`
needs neither.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from . import _native, spec
from ._checks import require

__all__ = [
    "METADATA_KEYS",
    "ONNX_FORMAT",
    "OnnxPolicy",
    "OPSET",
    "build_model",
    "check_observations",
    "deployment_metadata",
    "export_onnx",
    "load_onnx_metadata",
    "max_difference",
    "resolved_env_kwargs",
    "run_onnx",
]

#: The format tag in the `format` metadata entry; it changes when the metadata's meaning does.
ONNX_FORMAT = "a1posture-onnx/1"
#: The ONNX operator set the graph uses (and IR version 8, its own), for older runtimes too.
OPSET = 17
_IR_VERSION = 8

#: Every metadata key, in the order written.
METADATA_KEYS = (
    "format",
    "joint_names",
    "standing_pose",
    "joint_lower",
    "joint_upper",
    "action_head",
    "action_dim",
    "action_layout",
    "action_map",
    "action_scale",
    "posture_scale",
    "action_filter",
    "control_dt",
    "control_rate_hz",
    "pd_gains",
    "observation_dim",
    "observation_layout",
    "normalization",
    "network",
    "env_kwargs",
    "env_kwargs_given",
    "policy_metadata",
)

_POSTURE_AXES = ("roll", "pitch", "yaw", "height")


def _onnx() -> Any:
    return require("onnx", "onnx", "ONNX export")


def resolved_env_kwargs(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """Every setting of the env a policy was trained in: the spec's defaults (with the
    residual default of `action_scale`), then the `randomize` preset, then `env_kwargs`."""
    out = spec.env_defaults(bool(env_kwargs.get("residual", False)))
    preset = env_kwargs.get("randomize", out["randomize"])
    if preset not in _native.PRESETS:
        raise ValueError(f"env_kwargs: randomize: expected one of {sorted(_native.PRESETS)}, got {preset!r}")
    out.update(_native.PRESETS[preset])
    out.update(env_kwargs)
    return out


def _action_map(kw: dict[str, Any]) -> dict[str, str]:
    joints = "a[4:16]" if kw["action_head"] == "posture" else "a"
    applied = "the applied action: the network's, clipped to [-1, 1], then action_filter"
    if not kw["residual"]:
        return {
            "kind": "absolute",
            "a": applied,
            "description": "absolute on the joint limits: per joint and side, an action of ±1 "
            "reaches action_scale of the range from the standing pose to that limit",
            "joint_targets": f"standing_pose + action_scale * {joints} * where({joints} >= 0, "
            f"joint_upper - standing_pose, standing_pose - joint_lower), clipped to "
            "[joint_lower, joint_upper]",
        }
    posture = kw["action_head"] == "posture"
    ik = "ik(project(command + posture_scale * a[0:4]))" if posture else "ik(command)"
    return {
        "kind": "residual",
        "a": applied,
        "description": "residual on the IK targets: added to the analytic posture IK's joint "
        "targets (a1posture.kinematics.posture_ik) for the observed command, observation[0:4]"
        + (", corrected by the posture head and projected onto the feasible set "
           "(a1posture.kinematics.project)" if posture else ""),
        "joint_targets": f"{ik} + action_scale * {joints}, clipped to [joint_lower, joint_upper]",
    }


def _action_layout(kw: dict[str, Any]) -> list[dict[str, Any]]:
    joint = {"name": "joint", "offset": 0, "size": _native.ACT_DIM, "unit": "",
             "doc": "one action per joint, in joint_names order"}
    if kw["action_head"] != "posture":
        return [joint]
    posture = {"name": "posture_correction", "offset": 0, "size": 4, "unit": "",
               "doc": "roll, pitch, yaw, height corrections of the command, times posture_scale"}
    return [posture, {**joint, "offset": 4}]


def deployment_metadata(policy: Any) -> dict[str, Any]:
    """The metadata `export_onnx` writes for `policy` (a `TrainedPolicy`): a dict of
    `METADATA_KEYS` to JSON-serialisable values."""
    kw = resolved_env_kwargs(policy.env_kwargs)
    head = kw["action_head"]
    dim = policy.layers[-1][0].shape[0]
    alpha = float(kw["action_filter"])
    rate = float(kw["posture_integral"]) if head == "posture" else 0.0
    norm = None
    if policy.obs_mean is not None:
        norm = {
            "applied_in_graph": True,
            "formula": "clip((observation - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)",
            "mean": policy.obs_mean.tolist(),
            "var": policy.obs_var.tolist(),
            "epsilon": policy.epsilon,
            "clip_obs": policy.clip_obs,
        }
    meta = {
        "format": ONNX_FORMAT,
        "joint_names": list(_native.JOINT_NAMES),
        "standing_pose": list(_native.STANDING_POSE),
        "joint_lower": list(_native.JOINT_LOWER),
        "joint_upper": list(_native.JOINT_UPPER),
        "action_head": head,
        "action_dim": dim,
        "action_layout": _action_layout(kw),
        "action_map": _action_map(kw),
        "action_scale": float(kw["action_scale"]),
        "posture_scale": {ax: float(kw[f"posture_scale_{ax}"]) for ax in _POSTURE_AXES}
        if head == "posture"
        else None,
        "action_filter": {
            "alpha": alpha,
            "posture_integral": rate,
            "formula": "applied[t] = alpha * applied[t-1] + (1 - alpha) * clip(action[t], -1, 1)"
            + ("; the posture head's a[0:4] integrate instead: applied[t] = clip(applied[t-1] + "
               "posture_integral * clip(action[t], -1, 1), -1, 1)" if rate > 0 else "")
            + "; the joint targets and the next observation's prev_action and prev_posture_action "
            "segments are the applied action",
            "start": "applied[-1] at an episode's start is what its first observation's "
            "prev_posture_action and prev_action segments hold: zero with the residual map, "
            "with the absolute map the action that holds the starting pose",
        },
        "control_dt": float(kw["control_dt"]),
        "control_rate_hz": 1.0 / float(kw["control_dt"]),
        "pd_gains": {"kp": float(kw["kp"]), "kd": float(kw["kd"])},
        "observation_dim": _native.OBS_DIM,
        "observation_layout": [
            {"name": s.name, "offset": s.start, "size": s.size, "unit": s.unit, "doc": s.doc}
            for s in spec.OBSERVATION
        ],
        "normalization": norm,
        "network": {
            "layers": [{"inputs": int(w.shape[1]), "outputs": int(w.shape[0]), "activation": act}
                       for w, _, act in policy.layers],
            "squash": policy.squash,
            "output_clip": [-1.0, 1.0],
        },
        "env_kwargs": kw,
        "env_kwargs_given": dict(policy.env_kwargs),
        "policy_metadata": dict(policy.metadata),
    }
    return json.loads(json.dumps(meta, default=_plain))


def _plain(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, (np.ndarray, tuple)):
        return list(o)
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def build_model(policy: Any) -> Any:
    """The `onnx.ModelProto` of `policy` (a `TrainedPolicy`), metadata included, checked with
    `onnx.checker`."""
    onnx = _onnx()
    from onnx import TensorProto, helper, numpy_helper

    nodes: list[Any] = []
    inits: list[Any] = []

    def const(name: str, value: Any) -> str:
        inits.append(numpy_helper.from_array(np.asarray(value, np.float32), name))
        return name

    def node(op: str, inputs: list[str], name: str, **attrs: Any) -> str:
        nodes.append(helper.make_node(op, inputs, [name], name=name, **attrs))
        return name

    x = "observation"
    if policy.obs_mean is not None:
        # The mean as two float32 parts (hi + lo): a tight observation statistic divides by a
        # small std, and centring on hi then lo keeps float64's accuracy there.
        hi = policy.obs_mean.astype(np.float32)
        lo = policy.obs_mean - hi.astype(np.float64)
        x = node("Sub", [x, const("obs_mean", hi)], "obs_centred_hi")
        x = node("Sub", [x, const("obs_mean_residual", lo)], "obs_centred")
        x = node("Div", [x, const("obs_std", np.sqrt(policy.obs_var + policy.epsilon))], "obs_scaled")
        c = policy.clip_obs
        x = node("Clip", [x, const("obs_clip_min", -c), const("obs_clip_max", c)], "obs_normalized")
    for k, (w, b, act) in enumerate(policy.layers):
        y = node("Gemm", [x, const(f"layer{k}.weight", w), const(f"layer{k}.bias", b)],
                 f"layer{k}.linear", transB=1)
        x = _activation(node, act, y, f"layer{k}")
    if policy.squash:
        x = node("Tanh", [x], "squash")
    node("Clip", [x, const("action_min", -1.0), const("action_max", 1.0)], "action")

    dim = policy.layers[-1][0].shape[0]
    graph = helper.make_graph(
        nodes,
        "a1posture_policy",
        [helper.make_tensor_value_info("observation", TensorProto.FLOAT, ["batch", _native.OBS_DIM])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", dim])],
        inits,
    )
    from . import __version__

    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", OPSET)],
        ir_version=_IR_VERSION,
        producer_name="a1posture",
        producer_version=__version__,
        doc_string="A1 posture policy: observation (N, OBS_DIM) float32 to action (N, action_dim) "
        "in [-1, 1]; normalisation inside; deployment metadata in metadata_props (JSON values).",
    )
    helper.set_model_props(model, {k: json.dumps(v) for k, v in deployment_metadata(policy).items()})
    onnx.checker.check_model(model, full_check=True)
    return model


def _activation(node: Any, act: str, x: str, prefix: str) -> str:
    """The nodes of one of `TrainedPolicy`'s activations on `x`; returns the output's name."""
    if act == "Identity":
        return x
    if act == "Tanh":
        return node("Tanh", [x], f"{prefix}.tanh")
    if act == "ReLU":
        return node("Relu", [x], f"{prefix}.relu")
    if act == "ELU":
        return node("Elu", [x], f"{prefix}.elu", alpha=1.0)
    if act == "LeakyReLU":
        return node("LeakyRelu", [x], f"{prefix}.leaky_relu", alpha=0.01)
    if act == "SiLU":
        return node("Mul", [x, node("Sigmoid", [x], f"{prefix}.sigmoid")], f"{prefix}.silu")
    raise ValueError(f"activation {act!r} has no ONNX export; known: Identity, Tanh, ReLU, ELU, LeakyReLU, SiLU")


def export_onnx(policy: Any, path: str | Path) -> Path:
    """Writes `policy` (a `TrainedPolicy`) as an ONNX model with its deployment metadata."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(build_model(policy).SerializeToString())
    return out


def load_onnx_metadata(path: str | Path) -> dict[str, Any]:
    """The deployment metadata of an exported model: each `metadata_props` entry, JSON-decoded."""
    onnx = _onnx()
    model = onnx.load(str(path), load_external_data=False)
    meta = {p.key: json.loads(p.value) for p in model.metadata_props}
    if meta.get("format") != ONNX_FORMAT:
        raise ValueError(f"{path}: expected metadata format {ONNX_FORMAT!r}, got {meta.get('format')!r}")
    return meta


def run_onnx(model: Any, observations: Any) -> np.ndarray:
    """Actions (N, action_dim) of an exported model (a path or an onnxruntime session) for
    observations (N, OBS_DIM), run with ONNX Runtime on the CPU."""
    if isinstance(model, (str, Path)):
        ort = require("onnxruntime", "onnx", "running an ONNX policy")
        model = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    obs = np.asarray(observations, np.float32).reshape(-1, _native.OBS_DIM)
    return model.run(["action"], {"observation": obs})[0]


class OnnxPolicy:
    """An exported model run with ONNX Runtime, with SB3's `predict` and the `env_kwargs` of
    its metadata: what `evaluation.evaluate` and the controllers take as a policy."""

    def __init__(self, path: str | Path):
        ort = require("onnxruntime", "onnx", "running an ONNX policy")
        self.path = Path(path)
        self.session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        self.metadata = {k: json.loads(v) for k, v in self.session.get_modelmeta().custom_metadata_map.items()}
        if self.metadata.get("format") != ONNX_FORMAT:
            raise ValueError(f"{path}: expected metadata format {ONNX_FORMAT!r}, got {self.metadata.get('format')!r}")
        self.env_kwargs = dict(self.metadata["env_kwargs_given"])

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """Actions (N, action_dim) for observations (N, OBS_DIM), or (action_dim,) for one."""
        obs = np.asarray(observation, np.float32)
        actions = run_onnx(self.session, obs)
        return (actions[0] if obs.ndim == 1 else actions), None


def max_difference(model: Any, policy: Any, observations: Any) -> float:
    """The largest |ONNX Runtime action - `policy.predict` action| over `observations`."""
    obs = np.asarray(observations, np.float32).reshape(-1, _native.OBS_DIM)
    diff = np.abs(run_onnx(model, obs).astype(np.float64) - policy.predict(obs)[0])
    return float(diff.max()) if diff.size else math.nan


def check_observations(policy: Any, steps: int = 500, random: int = 2000, seed: int = 0) -> np.ndarray:
    """Observations (steps + random, OBS_DIM) float32 to compare an export on: `steps` of
    `policy` acting in the env it was trained in (reset when an episode ends), then `random`
    drawn around its normalisation statistics (mean ± 3 std, so some reach the clip) or from
    a unit normal without them."""
    import gymnasium as gym

    rows = []
    if steps > 0:
        env = gym.make("A1Posture-v0", **policy.env_kwargs)
        obs, _ = env.reset(seed=seed)
        for _ in range(steps):
            rows.append(obs)
            obs, _, terminated, truncated, _ = env.step(policy.predict(obs)[0])
            if terminated or truncated:
                obs, _ = env.reset()
        env.close()
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(random, _native.OBS_DIM))
    if policy.obs_mean is not None:
        z = policy.obs_mean + 3.0 * np.sqrt(policy.obs_var) * z
    rows.extend(z)
    return np.asarray(rows, np.float32).reshape(-1, _native.OBS_DIM)
