"""The shipped model: the URDF compiled into the core, and the file path given to other loaders."""

from __future__ import annotations

import a1posture
from a1posture import _native
from a1posture._model import model_text


def test_model_path_is_a_file_holding_the_embedded_urdf():
    path = a1posture.model_path()
    assert path.is_file() and path.suffix == ".urdf"
    assert path.read_text(encoding="utf-8") == _native.MODEL_URDF
    assert "FR_hip_joint" in _native.MODEL_URDF and _native.MODEL_URDF.lstrip().startswith("<")
    assert a1posture.model_path() == path  # written once, found again


def test_model_path_rewrites_a_damaged_cache_file(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    path = a1posture.model_path()
    assert tmp_path in path.parents
    path.write_text("not a urdf", encoding="utf-8")
    assert a1posture.model_path().read_text(encoding="utf-8") == _native.MODEL_URDF


def test_model_path_falls_back_when_the_cache_dir_is_not_writable(tmp_path, monkeypatch):
    blocked = tmp_path / "blocked"
    blocked.write_text("a file where the cache directory would be")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocked))
    path = a1posture.model_path()
    assert blocked not in path.parents and path.read_text(encoding="utf-8") == _native.MODEL_URDF


def test_model_text_of_none_is_the_embedded_urdf_and_of_a_path_is_that_file(tmp_path):
    assert model_text(None) == _native.MODEL_URDF
    other = tmp_path / "other.urdf"
    other.write_text("<robot name='x'/>", encoding="utf-8")
    assert model_text(str(other)) == "<robot name='x'/>"
