"""The default Simulator against the stored MuJoCo references F1-F3 (WORKLOAD.md tolerances).

The references in tests/data/mujoco_f{1,2,3}.npz come from benchmarks/mujoco_reference.py
("rigid" contact setting: elliptic cone, impratio 100, noslip, stiff solref, dt 0.0005);
no MuJoCo is needed here. docs/physics.md explains the reference and the default settings.
"""

from pathlib import Path

import numpy as np
import pytest
from a1posture import IMPULSE_JOINTS
from a1posture import fidelity as F

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="module", params=["f1", "f2", "f3"])
def scenario(request):
    ref = F.load_reference(DATA / f"mujoco_{request.param}.npz")
    return request.param, ref, F.replay(ref)


def test_references_are_the_converged_rigid_mujoco_setting():
    for name in ("f1", "f2", "f3"):
        ref = F.load_reference(DATA / f"mujoco_{name}.npz")
        assert str(ref["contact"]) == "rigid"
        assert str(ref["cone"]) == "elliptic" and float(ref["impratio"]) >= 10.0
        assert float(ref["physics_dt"]) <= 0.0005
        assert ref["joint_targets"].shape == (len(ref["time"]), 12)
        assert np.isfinite(ref["base_pos"]).all()


def test_default_simulator_is_within_every_tolerance(scenario):
    name, ref, ours = scenario
    errors = F.compare(ours, ref)
    assert not errors.fell, name
    for key, tol in F.TOLERANCES.items():
        assert getattr(errors, key) <= tol, f"{name} {key}: {getattr(errors, key):.4g} > {tol}"
    assert errors.within()


@pytest.mark.parametrize("name", ["f1", "f2", "f3"])
def test_impulse_joints_at_their_setting_are_within_every_tolerance(name):
    """`IMPULSE_JOINTS`, rapier's impulse joints at the setting calibrated for them."""
    ref = F.load_reference(DATA / f"mujoco_{name}.npz")
    errors = F.compare(F.replay(ref, **IMPULSE_JOINTS), ref)
    assert errors.within(), f"{name}: {errors}"


def test_replay_is_deterministic():
    ref = F.load_reference(DATA / "mujoco_f1.npz")
    short = {k: (v[:50] if k in ("joint_targets", "base_pos", "base_quat", "time") else v) for k, v in ref.items()}
    a, b = F.replay(short), F.replay(short)
    np.testing.assert_array_equal(a["base_pos"], b["base_pos"])
    np.testing.assert_array_equal(a["base_quat"], b["base_quat"])


def test_compare_flags_a_wrong_simulator():
    """The check has teeth: rapier's pre-sweep settings (soft contacts, one substep, rapier's
    own PD discretisation) miss the F3 tolerances by far."""
    ref = F.load_reference(DATA / "mujoco_f3.npz")
    old = F.replay(
        ref,
        joint_model="multibody",
        solver_iterations=1,
        pgs_iterations=16,
        contact_frequency=60.0,
        contact_damping_ratio=10.0,
        explicit_pd_spring=False,
    )
    errors = F.compare(old, ref)
    assert not errors.within()
    assert errors.yaw > F.TOLERANCES["yaw"] and errors.drift > F.TOLERANCES["drift"]
