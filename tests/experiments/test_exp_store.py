"""Atomic writes and provenance of the results store."""

import json

import pytest

from dqadmittance.experiments.store import (
    atomic_write,
    atomic_write_json,
    config_differences,
    git_revision,
    package_versions,
)


def test_atomic_write_replaces_or_leaves_untouched(tmp_path):
    target = tmp_path / "x.json"
    atomic_write_json(target, {"a": 1})
    assert json.loads(target.read_text()) == {"a": 1}

    def half_then_fail(tmp):
        tmp.write_text('{"a": 2')
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, half_then_fail)
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_atomic_write_keeps_the_suffix_for_npz(tmp_path):
    import numpy as np

    seen = []

    def writer(tmp):
        seen.append(tmp.name)
        np.savez(tmp, a=np.arange(3))

    path = atomic_write(tmp_path / "t.npz", writer)
    assert seen[0].endswith(".npz") and np.load(path)["a"].tolist() == [0, 1, 2]
    assert [p.name for p in tmp_path.iterdir()] == ["t.npz"]


def test_json_nan_is_null(tmp_path):
    atomic_write_json(tmp_path / "n.json", {"v": float("nan"), "w": [float("inf"), 1.0]})
    assert json.loads((tmp_path / "n.json").read_text()) == {"v": None, "w": [None, 1.0]}


def test_config_differences_are_dotted():
    a = {"campaign": {"duration": 75.0, "q0": [[0, 1]]}, "seed": 1}
    b = {"campaign": {"duration": 10.0, "q0": [[0, 1]]}, "seed": 1, "new": {"k": 2}}
    assert config_differences(a, b) == [
        "campaign.duration: stored 75.0, requested 10.0",
        "new.k: stored '<absent>', requested 2",
    ]


def test_provenance(tmp_path):
    v = package_versions()
    assert v["numpy"] and v["python"].startswith("3.")
    assert git_revision(tmp_path) is None
    repo = tmp_path / "r"
    (repo / ".git" / "refs" / "heads").mkdir(parents=True)
    (repo / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    (repo / ".git" / "refs" / "heads" / "main").write_text("abc123\n")
    (repo / "src").mkdir()
    assert git_revision(repo / "src") == "abc123"
    (repo / ".git" / "refs" / "heads" / "main").unlink()
    (repo / ".git" / "packed-refs").write_text("# pack\ndef456 refs/heads/main\n")
    assert git_revision(repo / "src") == "def456"


def test_public_names_resolve_and_import_is_light():
    import subprocess
    import sys

    import dqadmittance.experiments as ex

    for name in ex.__all__:
        assert getattr(ex, name) is not None
    code = "import sys, dqadmittance.experiments; print('mujoco' in sys.modules, 'matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]
