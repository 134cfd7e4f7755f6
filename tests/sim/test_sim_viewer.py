"""The live view (sim/viewer.py), run_trial's on_step hook and ``simulate --view``.

No display exists in CI: the viewer is a stand-in handle recording its syncs; the headless
paths (no display variable, a display that cannot be opened) are the real ones.
"""

import os
import time

import numpy as np
import pytest

from dqadmittance.cli import main
from dqadmittance.errors import InvalidInputError
from dqadmittance.sim import trial
from dqadmittance.sim.testbed import Payload
from dqadmittance.sim.trial import TrialLog, TrialSpec, run_trial
from dqadmittance.sim.viewer import LiveView, display_problem, open_view

SPEC = TrialSpec(controller="tac", duration=0.3, payload=Payload(mass=0.44, t_on=0.1))
HEADLESS = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}


class FakeHandle:
    """What launch_passive returns, recording the simulated time of each sync."""

    def __init__(self, model, data, running_for=None):
        self.model, self.data = model, data
        self.synced_at: list[float] = []
        self.closed = False
        self.running_for = running_for  # is_running() turns False after this many syncs

    def sync(self):
        self.synced_at.append(float(self.data.time))

    def is_running(self):
        return self.running_for is None or len(self.synced_at) < self.running_for

    def close(self):
        self.closed = True


def _launcher(**kwargs):
    handles = []

    def launch(model, data):
        handles.append(FakeHandle(model, data, **kwargs))
        return handles[-1]

    return launch, handles


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_live_view_syncs_every_few_steps_and_leaves_the_log_unchanged(backend):
    launch, handles = _launcher()
    with LiveView(every=3, realtime=False, launch=launch) as view:
        log = run_trial(SPEC, backend=backend, on_step=view)
    (h,) = handles
    assert h.closed and view.handle is None
    T = SPEC.steps
    assert view.frames == len(h.synced_at) == T // 3
    # synced after steps 3, 6, ...: the plant's clock then is (k + 1) Ts
    assert np.allclose(h.synced_at, SPEC.Ts * np.arange(3, T + 1, 3))
    assert log.equals(run_trial(SPEC, backend=backend))  # the view only reads the plant


def test_on_step_is_called_once_per_step_with_the_plant():
    calls = []
    log = run_trial(SPEC, on_step=lambda k, plant: calls.append((k, plant.time)))
    assert [k for k, _ in calls] == list(range(len(log)))
    assert np.allclose([t for _, t in calls], SPEC.Ts * np.arange(1, len(log) + 1))


def test_on_step_must_be_callable():
    with pytest.raises(InvalidInputError, match="on_step must be callable"):
        run_trial(SPEC, on_step=3)


def test_an_exception_in_on_step_ends_the_trial_with_it():
    def hook(k, plant):
        if k == 5:
            raise RuntimeError("viewer broke")

    with pytest.raises(RuntimeError, match="viewer broke"):
        run_trial(SPEC, on_step=hook)


def test_closing_the_window_stops_the_syncs_not_the_trial():
    launch, handles = _launcher(running_for=4)
    with LiveView(every=1, realtime=False, launch=launch) as view:
        log = run_trial(SPEC, on_step=view)
    assert len(log) == SPEC.steps and log.meta["status"] == "ok"
    assert view.frames == 4 and len(handles[0].synced_at) == 4


def test_realtime_pacing_keeps_the_run_behind_the_wall_clock():
    launch, _ = _launcher()
    spec = SPEC.replace(duration=0.4)
    run_trial(spec)  # warm
    t0 = time.perf_counter()
    with LiveView(every=2, realtime=True, launch=launch) as view:
        run_trial(spec, on_step=view)
    assert time.perf_counter() - t0 >= 0.4 - spec.Ts


def test_a_viewer_that_does_not_start_is_a_note_and_the_trial_runs():
    notes = []

    def launch(model, data):
        raise RuntimeError("`launch_passive` requires that the Python script be run under `mjpython` on macOS")

    view = LiveView(launch=launch, say=notes.append)
    log = run_trial(SPEC, on_step=view)
    assert log.meta["status"] == "ok" and len(log) == SPEC.steps
    assert view.frames == 0 and "mjpython" in view.problem
    assert notes == [f"dqadmittance: note: no live view: the MuJoCo viewer did not start: {view.problem.split(': ', 1)[1]}; the trial runs without it"]


def test_the_ideal_plant_has_nothing_to_show():
    notes = []
    launch, handles = _launcher()
    view = LiveView(launch=launch, say=notes.append)
    run_trial(SPEC.replace(payload=None), plant="ideal", on_step=view)
    assert not handles and len(notes) == 1 and "IdealPlant has no MuJoCo model" in notes[0]


def test_live_view_options_are_checked():
    for bad in (0, -1, 1.5, True, "3"):
        with pytest.raises(InvalidInputError, match="every must be an integer >= 1"):
            LiveView(every=bad)


def test_headless_is_detected_before_mujoco_would_end_the_process():
    assert display_problem(HEADLESS) == "no display: neither DISPLAY nor WAYLAND_DISPLAY is set (headless)"
    assert open_view(env=HEADLESS) == (None, display_problem(HEADLESS))
    why = display_problem({**HEADLESS, "DISPLAY": ":7391"})
    assert why.startswith("no window can be opened on display ':7391': GLFW cannot start")


def test_simulate_view_headless_notes_it_and_writes_the_same_trial(tmp_path, capsys, monkeypatch):
    for key in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(key, raising=False)
    argv = ["simulate", "--controller", "tpid", "--duration", "0.3", "--quiet", "--no-snapshot"]
    assert main([*argv, "--view", "--out", str(tmp_path / "view")]) == 0
    err = capsys.readouterr().err
    assert "dqadmittance: note: --view: no display: neither DISPLAY nor WAYLAND_DISPLAY is set (headless); the trial runs without the viewer" in err
    assert main([*argv, "--out", str(tmp_path / "plain")]) == 0
    a = TrialLog.load(tmp_path / "view" / "trial-tpid-seed0.npz")
    b = TrialLog.load(tmp_path / "plain" / "trial-tpid-seed0.npz")
    assert len(a) == 60 and a.fields == b.fields
    assert all(np.array_equal(a[k], b[k]) for k in a.fields)


def test_simulate_view_needs_the_mujoco_plant(tmp_path, capsys):
    assert main(["simulate", "--plant", "ideal", "--view", "--duration", "0.1", "--quiet", "--out", str(tmp_path)]) == 2
    assert "--view needs --plant mujoco" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_the_hot_path_is_untouched_without_on_step(monkeypatch):
    """No wrapper is installed on the loop when on_step is None."""
    seen = []
    original = trial._FusedLoop.run

    def run(self, *args, **kwargs):
        seen.append("_end_step" in self.__dict__)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(trial._FusedLoop, "run", run)
    run_trial(SPEC, core=False)  # the Python fused loop (the core loop has no hook to install)
    run_trial(SPEC, on_step=lambda k, plant: None)
    assert seen == [False, True]
