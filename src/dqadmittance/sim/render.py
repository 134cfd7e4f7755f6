"""Offscreen pictures of the MuJoCo testbed: PNG snapshots and (if an encoder exists) MP4.

Uses ``mujoco.Renderer`` headless: importing this module (or a command that draws pictures)
calls :func:`use_offscreen_gl`, which sets ``MUJOCO_GL=osmesa`` when the variable is unset, no
display exists and MuJoCo is not loaded yet (Debian: ``apt-get install libosmesa6``, done by
``make setup``); a value the user set is never changed.
Renderers are always closed explicitly. Without a working GL backend every function raises
:class:`RenderError` saying what to install. MP4 needs ``imageio`` with ``imageio-ffmpeg``, or an
``ffmpeg`` executable on PATH; without either :func:`save_video` raises :class:`RenderError`.
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np

from ..errors import DQAdmittanceError

DEFAULT_WIDTH, DEFAULT_HEIGHT = 640, 480


def use_offscreen_gl() -> str | None:
    """Choose MuJoCo's offscreen OpenGL backend before MuJoCo is loaded, where rendering is wanted.

    Sets ``MUJOCO_GL=osmesa`` only on Linux, when ``MUJOCO_GL`` is unset, there is no
    ``DISPLAY`` and ``mujoco`` is not imported yet (it reads the variable once, at import).
    A value the user set is kept.  Returns the resulting ``MUJOCO_GL`` (``None``: unset).
    """
    if (
        sys.platform.startswith("linux")
        and "MUJOCO_GL" not in os.environ
        and not os.environ.get("DISPLAY")
        and "mujoco" not in sys.modules
    ):
        os.environ["MUJOCO_GL"] = "osmesa"
    return os.environ.get("MUJOCO_GL")


use_offscreen_gl()  # importing the renderer is a request to render


class RenderError(DQAdmittanceError, RuntimeError):
    """Offscreen rendering or video encoding is unavailable here (the message says why)."""


def write_png(path, rgb: np.ndarray) -> Path:
    """Write an (H, W, 3) uint8 image as PNG (stdlib only), atomically."""
    img = np.ascontiguousarray(rgb, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise RenderError(f"expected an (H, W, 3) image, got shape {img.shape}")
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[i].tobytes() for i in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(png)
    os.replace(tmp, path)
    return path


def _camera():
    import mujoco

    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (0.3, 0.0, 0.55)
    cam.distance = 2.0
    cam.azimuth = 135.0
    cam.elevation = -20.0
    return cam


class Snapshotter:
    """An offscreen renderer for one model; use as a context manager or call :meth:`close`.

    Args:
        model: ``mujoco.MjModel`` (e.g. ``MujocoPlant.model``).
        width, height: image size in pixels (≤ the model's offscreen buffer, 960×720).
    """

    def __init__(self, model, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT):
        import mujoco

        if not hasattr(mujoco, "Renderer"):
            raise RenderError(
                f"MuJoCo has no offscreen renderer here (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}); "
                "install OSMesa (Debian: apt-get install libosmesa6) and set MUJOCO_GL=osmesa"
            )
        backend = getattr(getattr(mujoco, "GLContext", None), "__module__", "")
        if backend.endswith("glfw") and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
            # GLFW without a display aborts the process; MuJoCo picks the backend when it is
            # first imported, so MUJOCO_GL must be set before anything imports mujoco
            raise RenderError(
                "MuJoCo was loaded with the GLFW backend but there is no display; set MUJOCO_GL=osmesa "
                "in the environment before starting Python (Debian: apt-get install libosmesa6)"
            )
        try:
            self._renderer = mujoco.Renderer(model, height=int(height), width=int(width))
        except Exception as err:  # the GL backends raise assorted types (AttributeError, ImportError, ...)
            raise RenderError(
                f"offscreen OpenGL is unavailable (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}): "
                f"{type(err).__name__}: {err}. Install OSMesa (Debian: apt-get install libosmesa6) "
                "and set MUJOCO_GL=osmesa, or EGL with MUJOCO_GL=egl"
            ) from err
        self._camera = _camera()

    def render(self, data) -> np.ndarray:
        """The current scene of ``data`` as an (H, W, 3) uint8 array."""
        self._renderer.update_scene(data, camera=self._camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        r = getattr(self, "_renderer", None)
        if r is not None:
            r.close()
            self._renderer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def snapshot(plant, path, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT) -> Path:
    """Write a PNG of the plant's current state (a :class:`~.mujoco_plant.MujocoPlant`)."""
    import mujoco

    mujoco.mj_forward(plant.model, plant.data)
    with Snapshotter(plant.model, width, height) as snap:
        img = snap.render(plant.data)
    return write_png(path, img)


def snapshot_log(log, path, step: int = -1, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT) -> Path:
    """Write a PNG of a trial log's true configuration at row ``step`` (default: the last),
    on the testbed of its spec (payload drawn if attached at that time)."""
    from .mujoco_plant import MujocoPlant
    from .testbed import Payload, TestbedConfig

    spec = log.meta["spec"]
    payload = None if spec.get("payload") is None else Payload(**spec["payload"])
    plant = MujocoPlant(TestbedConfig(**spec["testbed"]), Ts=spec["Ts"], payload=payload, robot=_plant_robot(spec))
    k = int(step) % len(log)
    plant.reset(np.asarray(log.q_true[k], dtype=float))
    # the control step of row k (a compact stored log keeps every few steps), so that the payload shows as at that time
    plant._steps = int(round(float(log.t[k]) / spec["Ts"])) if "t" in log.arrays else k
    plant._sync_payload()
    return snapshot(plant, path, width, height)


def encoder_available() -> str | None:
    """``"imageio"`` or ``"ffmpeg"`` if an MP4 encoder is available, else ``None``."""
    try:
        import imageio_ffmpeg  # noqa: F401
        import imageio  # noqa: F401

        return "imageio"
    except ImportError:
        pass
    return "ffmpeg" if shutil.which("ffmpeg") else None


def save_video(frames, path, fps: float = 30.0) -> Path:
    """Encode (H, W, 3) uint8 frames as MP4 (H.264).

    Raises:
        RenderError: no encoder here (install ``imageio imageio-ffmpeg`` or ``ffmpeg``).
    """
    how = encoder_available()
    if how is None:
        raise RenderError("no MP4 encoder available: install 'imageio' + 'imageio-ffmpeg' (pip) or an 'ffmpeg' executable; PNG snapshots still work")
    frames = [np.ascontiguousarray(f, dtype=np.uint8) for f in frames]
    if not frames:
        raise RenderError("no frames to encode")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if how == "imageio":
        import imageio

        with imageio.get_writer(str(path), fps=fps, codec="libx264", macro_block_size=1) as writer:
            for f in frames:
                writer.append_data(f)
        return path
    h, w, _ = frames[0].shape
    cmd = ["ffmpeg", "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
           "-r", f"{fps:g}", "-i", "-", "-pix_fmt", "yuv420p", "-vcodec", "libx264", str(path)]
    proc = subprocess.run(cmd, input=b"".join(f.tobytes() for f in frames), capture_output=True)
    if proc.returncode != 0:
        raise RenderError(f"ffmpeg failed: {proc.stderr.decode(errors='replace')[-500:]}")
    return path


def video_of_log(log, path, fps: float = 30.0, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT) -> Path:
    """MP4 replay of a trial log's true joint trajectory (needs an encoder, see :func:`save_video`)."""
    from .mujoco_plant import MujocoPlant
    from .testbed import Payload, TestbedConfig

    if encoder_available() is None:
        save_video([], path)  # raises the clear error
    spec = log.meta["spec"]
    payload = None if spec.get("payload") is None else Payload(**spec["payload"])
    plant = MujocoPlant(TestbedConfig(**spec["testbed"]), Ts=spec["Ts"], payload=payload, robot=_plant_robot(spec))
    import mujoco

    every = max(1, int(round(1.0 / (fps * spec["Ts"]))))
    frames = []
    with Snapshotter(plant.model, width, height) as snap:
        for k in range(0, len(log), every):
            plant.data.qpos[: plant.n] = log.q_true[k]
            plant._steps = k
            plant._sync_payload()
            mujoco.mj_forward(plant.model, plant.data)
            frames.append(snap.render(plant.data))
    return save_video(frames, path, fps=1.0 / (every * spec["Ts"]))



def _plant_robot(spec: dict):
    """The ``robot`` argument of the replay plant from a logged spec: the name of a built-in
    robot, or the URDF arm's model with the plant's armature (a log made before the robot was
    logged: the LWR4+)."""
    from . import robot_choice
    from .testbed import TestbedConfig

    robot, effector = spec.get("robot", "lwr4"), spec.get("robot_effector")
    if effector is None:
        return robot
    cfg = TestbedConfig(**spec["testbed"])
    return robot_choice.robot_model(robot, effector, armature=cfg.plant_armature(robot_choice.rotor_inertia(robot, effector)))

__all__ = ["RenderError", "Snapshotter", "encoder_available", "save_video", "snapshot", "snapshot_log", "video_of_log", "write_png"]
