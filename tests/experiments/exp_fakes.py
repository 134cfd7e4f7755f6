"""Fake trial functions for the experiment-layer tests (no simulation)."""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import numpy as np

from dqadmittance.errors import DivergenceError


class FakeLog:
    """The parts of a TrialLog the experiment layer uses: ``meta``, ``save``, arrays."""

    def __init__(self, request, status="ok", reason=None, steps=50):
        t = np.arange(steps) * request.Ts
        rng = np.random.default_rng(request.seed)
        self.t = t
        self.d = np.abs(rng.normal(0.1, 0.02, steps)) * np.exp(-t)
        self.tau_cmd = rng.normal(0.0, 1.0, (steps, 7))
        self.meta = {"controller": request.controller, "seed": request.seed, "status": status, "reason": reason,
                     "spec": request.to_dict()}

    def save(self, path):
        np.savez(path, t=self.t, d=self.d, tau_cmd=self.tau_cmd)

    @staticmethod
    def load(path):
        with np.load(path) as z:
            return {k: z[k] for k in z.files}


class BrokenSaveLog(FakeLog):
    """A log whose save writes half a file and then fails."""

    def save(self, path):
        Path(path).write_bytes(b"PK\x03\x04 partial")
        raise OSError("disk full (simulated)")


class FakeTrial:
    """Picklable fake ``trial_fn``: records each call as a file in ``calls_dir``.

    Args:
        interrupt_after: raise KeyboardInterrupt on the call after this many calls.
        diverge: ids whose trial diverges (raises DivergenceError with a partial log).
        fail: ids whose trial raises RuntimeError.
        broken_save: ids whose log fails while saving.
    """

    def __init__(self, calls_dir, interrupt_after=None, diverge=(), fail=(), broken_save=()):
        self.calls_dir = str(calls_dir)
        self.interrupt_after = interrupt_after
        self.diverge = set(diverge)
        self.fail = set(fail)
        self.broken_save = set(broken_save)
        os.makedirs(self.calls_dir, exist_ok=True)

    def calls(self, trial_id=None):
        names = os.listdir(self.calls_dir)
        if trial_id is None:
            return len(names)
        return sum(1 for n in names if n.rsplit("@", 1)[0] == trial_id)

    def called_ids(self):
        return [n.rsplit("@", 1)[0] for n in os.listdir(self.calls_dir)]

    def __call__(self, request):
        if self.interrupt_after is not None and self.calls() >= self.interrupt_after:
            raise KeyboardInterrupt
        Path(self.calls_dir, f"{request.id}@{uuid.uuid4().hex}").touch()
        if request.id in self.fail:
            raise RuntimeError("simulated bug")
        if request.id in self.diverge:
            raise DivergenceError("joint speed beyond bound (simulated)", step=7, log=FakeLog(request, "diverged", "speed"))
        if request.id in self.broken_save:
            return BrokenSaveLog(request)
        return FakeLog(request)


def fake_metrics(log):
    return {"total_d": float(np.sqrt(np.sum(log.d ** 2))), "max_u": float(np.abs(log.tau_cmd).max())}
