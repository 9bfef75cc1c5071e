"""The declared spec: one declaration of every setting, observation segment, info key and
reward term, and everything Python derives from it (kwargs, docs, stubs, spaces, infos)."""

import ast
import inspect
import math
from pathlib import Path

import a1posture
import gymnasium as gym
import numpy as np
import pytest
from a1posture import _native, spec
from a1posture.env import A1PostureEnv
from a1posture.vector import A1PostureVectorEnv

ROOT = Path(__file__).resolve().parents[1]
NUMERIC = [s for s in spec.SETTINGS if s.type in ("float", "int")]


def test_env_kwargs_are_the_declared_defaults_and_what_a_default_env_runs_with():
    assert list(spec.ENV_KWARGS) == [s.name for s in spec.SETTINGS]
    assert a1posture.ENV_KWARGS is spec.ENV_KWARGS
    env = A1PostureEnv(max_episode_steps=spec.ENV_KWARGS["max_episode_steps"])
    assert env.config == spec.ENV_KWARGS
    assert a1posture.Simulator().config == spec.PHYSICS_KWARGS


def test_mode_dependent_defaults_come_from_the_core():
    assert gym.make("A1Posture-v0", residual=True).unwrapped.config["action_scale"] == 0.1
    assert gym.make("A1Posture-v0").unwrapped.config["action_scale"] == 1.0
    assert gym.make("A1Posture-v0", residual=True, action_scale=0.3).unwrapped.config["action_scale"] == 0.3
    assert A1PostureVectorEnv(2, residual=True).config["action_scale"] == 0.1
    assert spec.env_defaults(residual=True)["action_scale"] == 0.1


def test_docstring_tables_are_generated_from_the_spec():
    doc = inspect.cleandoc(A1PostureEnv.__doc__)
    for table in (spec.arguments_table(), spec.observation_table(), spec.reward_table(), spec.info_table()):
        assert table in doc
    for s in spec.SETTINGS:
        assert f"`{s.name}`" in doc
    for seg in spec.OBSERVATION:
        assert f"`{seg.name}`" in doc
    for t in spec.REWARD:
        assert f"`{t.name}`" in doc and f"`{t.weight}`" in doc


def test_stub_declares_every_public_name_and_method_of_the_native_module():
    tree = ast.parse((ROOT / "python/a1posture/_native.pyi").read_text())
    stub: dict[str, set[str]] = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            stub[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        elif isinstance(node, ast.AnnAssign):
            stub[node.target.id] = set()
        elif isinstance(node, ast.FunctionDef):
            stub[node.name] = set()
    public = {n for n in dir(_native) if not n.startswith("_")}
    assert public <= set(stub), f"missing from _native.pyi: {sorted(public - set(stub))}"
    for name in public:
        obj = getattr(_native, name)
        if isinstance(obj, type):
            methods = {m for m in vars(obj) if not m.startswith("_")}
            assert methods <= stub[name], f"{name} methods missing from the stub: {sorted(methods - stub[name])}"
            extra = stub[name] - {"__init__", "__new__"} - set(vars(obj))
            assert not extra, f"{name}: stub has {sorted(extra)}"


def test_observation_structure_follows_the_declared_segments():
    env = gym.make("A1Posture-v0", residual=True)
    structure = env.unwrapped.observation_structure
    assert list(structure) == [seg.name for seg in spec.OBSERVATION]
    assert sum(structure.values()) == _native.OBS_DIM == env.observation_space.shape[0]
    starts = np.cumsum([0] + list(structure.values()))[:-1]
    assert [seg.start for seg in spec.OBSERVATION] == list(starts)
    seg = {s.name: slice(s.start, s.start + s.size) for s in spec.OBSERVATION}
    priv = {s.name: slice(s.start, s.start + s.size) for s in spec.PRIVILEGED}
    obs, _ = env.reset(seed=4)
    for _ in range(30):
        a = np.full(12, 0.1, np.float32)
        obs, _, _, _, info = env.step(a)
        # The observed height is the controller's estimate; the truth is privileged.
        assert obs[seg["height"]][0] == pytest.approx(info["posture"][3], abs=2e-3)
        assert info["privileged"][priv["true_height"]][0] == pytest.approx(info["posture"][3], abs=1e-6)
        np.testing.assert_allclose(obs[seg["prev_action"]], a)
        np.testing.assert_allclose(obs[seg["command"]], env.unwrapped._native.command()[0], atol=1e-6)
    assert A1PostureVectorEnv(2).observation_structure == structure


def test_info_keys_are_the_declared_ones_in_every_front():
    declared = {k.name: k for k in spec.INFO}
    assert {f"reward_{t.name}" for t in spec.REWARD} <= set(declared)
    env = gym.make("A1Posture-v0")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(12, np.float32))
    episode = {k.name for k in spec.EPISODE_INFO}  # the episode's drawn values, as in the reset info
    assert set(info) == set(declared) | episode
    for name, k in declared.items():
        v = np.asarray(info[name])
        assert v.shape == (() if k.size == 1 else (k.size,)), name
        assert v.dtype == np.dtype(k.dtype), name
    venv = A1PostureVectorEnv(3)
    venv.reset(seed=0)
    _, _, _, _, vinfo = venv.step(np.zeros((3, 12)))
    assert {k for k in vinfo if not k.startswith("_")} == set(declared) | episode
    for name, k in declared.items():
        assert vinfo[name].shape == ((3,) if k.size == 1 else (3, k.size)), name
    sb3 = pytest.importorskip("a1posture.sb3")
    v = sb3.make_vec_env(2, seed=0)
    v.reset()
    _, _, _, infos = v.step(np.zeros((2, 12), np.float32))
    assert set(declared) <= set(infos[0])


@pytest.mark.parametrize("s", NUMERIC, ids=[s.name for s in NUMERIC])
def test_every_numeric_setting_rejects_values_outside_its_range(s):
    below = s.min if s.min_exclusive else s.min - (1 if s.type == "int" else max(1e-3, abs(s.min) * 0.5))
    above = s.max + (1 if s.type == "int" else max(1e-3, abs(s.max)))
    bad = [below, above] + ([math.nan, math.inf] if s.type == "float" else [2**70])
    for v in bad:
        with pytest.raises(ValueError, match=s.name) as err:
            A1PostureEnv(**{s.name: v})
        assert "expected" in str(err.value) and len(str(err.value)) < 400
    with pytest.raises(TypeError, match=s.name):
        A1PostureEnv(**{s.name: "1"})
    with pytest.raises(TypeError, match=s.name):
        A1PostureEnv(**{s.name: True})


def test_settings_that_depend_on_each_other_are_checked_together():
    with pytest.raises(ValueError, match="control_dt"):
        A1PostureEnv(physics_dt=0.02, control_dt=0.03)
    with pytest.raises(ValueError, match="physics_dt"):
        A1PostureEnv(physics_dt=0.0001, control_dt=0.2, solver_iterations=8)
    with pytest.raises(ValueError, match="num_envs"):
        A1PostureVectorEnv(0)


def test_unknown_kwargs_raise_typeerror_in_pythons_wording():
    for make in (lambda **k: gym.make("A1Posture-v0", **k), lambda **k: A1PostureVectorEnv(2, **k),
                 lambda **k: a1posture.Simulator(**k)):
        with pytest.raises(TypeError, match="got an unexpected keyword argument 'frameskip'"):
            make(frameskip=1)
    with pytest.raises(TypeError, match="residual"):
        a1posture.Simulator(residual=True)  # a task setting, not a physics one


def test_gym_make_max_episode_steps_sets_the_episode_length():
    for steps in (7, 1000):
        env = gym.make("A1Posture-v0", residual=True, max_episode_steps=steps)
        env.reset(seed=0)
        n, done = 0, False
        while not done:
            _, _, term, trunc, _ = env.step(np.zeros(12, np.float32))
            n += 1
            done = term or trunc
        assert (n, trunc, term) == (steps, True, False)
    assert gym.spec("A1Posture-v0").max_episode_steps == spec.ENV_KWARGS["max_episode_steps"]
    env = gym.wrappers.TimeAwareObservation(gym.make("A1Posture-v0", max_episode_steps=50))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (_native.OBS_DIM + 1,)
    venv = gym.make_vec("A1Posture-v0", num_envs=2, max_episode_steps=5)
    venv.reset(seed=0)
    truncs = [venv.step(np.zeros((2, 12)))[3] for _ in range(5)]
    assert not any(t.any() for t in truncs[:4]) and truncs[4].all()


def test_render_fps_follows_control_dt():
    assert gym.make("A1Posture-v0").metadata["render_fps"] == 50
    slow = gym.make("A1Posture-v0", control_dt=0.04, physics_dt=0.02)
    assert slow.metadata["render_fps"] == 25 and slow.unwrapped.dt == 0.04
    assert A1PostureVectorEnv(1, control_dt=0.04, physics_dt=0.02).metadata["render_fps"] == 25


def test_live_commands_drive_the_single_and_the_vector_env():
    env = gym.make("A1Posture-v0", residual=True, commands="live", command_filter="none")
    env.reset(seed=0)
    out = env.unwrapped.set_command(0.0, 0.2, 0.0, 0.26)
    assert not out["command_clamped"]
    np.testing.assert_allclose(env.unwrapped.observation()[:4], [0.0, 0.2, 0.0, 0.26], atol=1e-6)
    for _ in range(60):
        _, _, term, trunc, info = env.step(np.zeros(12, np.float32))
        assert not (term or trunc)
    np.testing.assert_allclose(info["command"], [0.0, 0.2, 0.0, 0.26])
    assert abs(info["posture"][1] - 0.2) < 0.03
    out = env.unwrapped.set_command(1.5, 0.0, 0.0, 0.5)
    assert out["command_clamped"] and np.all(np.isfinite(out["command"]))
    _, _, _, _, info = env.step(np.zeros(12, np.float32))
    np.testing.assert_allclose(info["command_raw"], [1.5, 0.0, 0.0, 0.5])
    with pytest.raises(ValueError, match="finite"):
        env.unwrapped.set_command(0.0, math.nan, 0.0, 0.28)
    with pytest.raises(TypeError, match="height"):
        env.unwrapped.set_command(0.0, 0.0, 0.0, "0.28")

    venv = A1PostureVectorEnv(3, residual=True, command_filter="none")
    venv.reset(seed=1)
    cmds = np.tile([0.1, 0.0, 0.0, 0.27], (3, 1))
    projected, clamped = venv.set_command(cmds, mask=np.array([True, False, True]))
    assert not clamped.any()
    np.testing.assert_allclose(projected[[0, 2]], cmds[[0, 2]])
    _, _, _, _, info = venv.step(np.zeros((3, 12)))
    np.testing.assert_allclose(info["command"][[0, 2]], cmds[[0, 2]])
    with pytest.raises(ValueError, match=r"\(3, 4\)"):
        venv.set_command(np.zeros((2, 4)))


