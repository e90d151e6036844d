"""The cell's eye-in-hand camera as an MJPEG-over-HTTP stream that ``cv2.VideoCapture`` opens.

``GET /stream.mjpg`` answers ``multipart/x-mixed-replace`` with one JPEG part per frame (what
IP cameras serve; OpenCV's FFmpeg backend reads it as a video); ``GET /frame.jpg`` answers the
latest frame alone. Frames are rendered from snapshots of the cell's state (``qpos`` and the
mocap bodies) in a process of its own (:class:`CameraProcess`), with its own copy of the model,
so neither offscreen rendering nor JPEG encoding takes the GIL from the 500 Hz loop. Each part
carries ``X-Cell-Time``: the controller's ``timestamp`` of the state the frame shows (its
exposure on the controller's clock), so a client can use each frame's true age
(:class:`tendtree.skills.ur.mjpeg.StampedMjpegReader`); ``cv2.VideoCapture`` ignores it.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import socket
import threading
import time
from collections.abc import Callable

import cv2
import mujoco
import numpy as np

from tendtree.sim.pixel_noise import PixelNoise
from tendtree.sim.sim_robot import wrist_renderer
from tendtree.sim.ursim.tcp_server import TcpServer

log = logging.getLogger(__name__)

BOUNDARY = b"tendtreeframe"


class SnapshotRenderer:
    """Renders a named MuJoCo camera from ``qpos``/``mocap`` snapshots (own data and renderer),
    as :class:`~tendtree.sim.sim_robot.SimRobot`'s camera renders it: the same offscreen buffer
    (:func:`~tendtree.sim.sim_robot.wrist_renderer`, no multisampling) and pixel noise
    (:class:`~tendtree.sim.pixel_noise.PixelNoise`), a third of the cost of a multisampled frame
    with float noise (measured 8-10 ms vs 21-24 ms of CPU at 320×240 on the CPU renderer).

    Args:
        model: the cell's model (read only).
        camera: camera name in the model.
        width / height: image size [px].
        noise_px: std of Gaussian pixel noise [grey levels], as the simulated camera adds.
        seed: noise seed.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        camera: str,
        width: int,
        height: int,
        noise_px: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.model = model
        self.camera = camera
        self.width, self.height = width, height
        self._data = mujoco.MjData(model)
        self._renderer: mujoco.Renderer | None = None
        self._noise = PixelNoise(noise_px, np.random.default_rng(seed))

    def render(self, qpos: np.ndarray, mocap_pos: np.ndarray, mocap_quat: np.ndarray) -> np.ndarray:
        """RGB image (H, W, 3) uint8 of the scene in the given state (call from one thread)."""
        if self._renderer is None:
            self._renderer = wrist_renderer(self.model, self.width, self.height)
        d = self._data
        d.qpos[:] = qpos
        d.mocap_pos[:] = mocap_pos
        d.mocap_quat[:] = mocap_quat
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_camlight(self.model, d)
        self._renderer.update_scene(d, camera=self.camera)
        return self._noise(self._renderer.render())

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class CameraStream(TcpServer):
    """Renders frames at ``rate_hz`` from the latest snapshot and serves them over HTTP.

    Args:
        make_renderer: builds the renderer inside the render thread (GL contexts are per thread).
        host / port: where the HTTP server listens.
        rate_hz: frame rate [Hz] (wall clock).
        jpeg_quality: JPEG quality 1-100.
    """

    def __init__(
        self,
        make_renderer: Callable[[], SnapshotRenderer],
        host: str = "127.0.0.1",
        port: int = 8765,
        rate_hz: float = 30.0,
        jpeg_quality: int = 95,
    ) -> None:
        super().__init__(host, port, "camera", backlog=4)
        self.make_renderer = make_renderer
        self.rate_hz = rate_hz
        self.quality = jpeg_quality
        self._snap: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._snap_time = float("nan")
        self._snap_lock = threading.Lock()
        self._frame = threading.Condition()
        self._jpeg: bytes | None = None
        self._jpeg_time = float("nan")  # the cell time of the state the JPEG shows [s]
        self._seq = 0
        self.frames_rendered = 0

    def url(self) -> str:
        return f"http://{self.host}:{self.port}/stream.mjpg"

    def offer(
        self,
        qpos: np.ndarray,
        mocap_pos: np.ndarray,
        mocap_quat: np.ndarray,
        cell_time: float = float("nan"),
    ) -> None:
        """Give the renderer the newest state and its cell time [s] (cheap copy)."""
        with self._snap_lock:
            self._snap = (qpos.copy(), mocap_pos.copy(), mocap_quat.copy())
            self._snap_time = float(cell_time)

    def start(self) -> None:
        super().start()
        self._spawn(self._render_loop, "camera-render")

    def _render_loop(self) -> None:
        renderer = self.make_renderer()
        period = 1.0 / self.rate_hz
        next_t = time.perf_counter()
        try:
            while self._running.is_set():
                with self._snap_lock:
                    snap, snap_time = self._snap, self._snap_time
                with self._frame:
                    watched = bool(self._clients) or self._jpeg is None
                if snap is not None and watched:  # render only while someone watches
                    img = renderer.render(*snap)
                    ok, buf = cv2.imencode(
                        ".jpg", img[:, :, ::-1], [int(cv2.IMWRITE_JPEG_QUALITY), self.quality]
                    )
                    if ok:
                        with self._frame:
                            self._jpeg = buf.tobytes()
                            self._jpeg_time = snap_time
                            self._seq += 1
                            self.frames_rendered += 1
                            self._frame.notify_all()
                next_t += period
                delay = next_t - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                else:
                    next_t = time.perf_counter()
        finally:
            renderer.close()

    def _wait_frame(self, last: int, timeout: float = 1.0) -> tuple[int, bytes | None, bytes]:
        """(sequence number, JPEG, its stamp header line) of the newest frame."""
        with self._frame:
            if self._seq <= last:
                self._frame.wait(timeout)
            t = self._jpeg_time
            stamp = f"X-Cell-Time: {t:.6f}\r\n".encode() if np.isfinite(t) else b""
            return self._seq, self._jpeg, stamp

    def _serve(self, c: socket.socket) -> None:
        c.settimeout(5.0)
        req = b""
        while b"\r\n\r\n" not in req:
            chunk = c.recv(4096)
            if not chunk:
                return
            req += chunk
            if len(req) > 8192:  # no HTTP request of this stream is longer
                c.sendall(b"HTTP/1.0 431 Request Header Fields Too Large\r\n\r\n")
                return
        path = req.split(b" ", 2)[1] if req.count(b" ") >= 2 else b"/"
        if path.startswith(b"/frame.jpg"):
            _, jpeg, stamp = self._wait_frame(0)
            if jpeg is None:
                c.sendall(b"HTTP/1.0 503 Service Unavailable\r\n\r\n")
                return
            c.sendall(
                b"HTTP/1.0 200 OK\r\nContent-Type: image/jpeg\r\n"
                + stamp
                + b"Content-Length: "
                + str(len(jpeg)).encode()
                + b"\r\n\r\n"
                + jpeg
            )
            return
        if not path.startswith(b"/stream"):
            c.sendall(b"HTTP/1.0 404 Not Found\r\n\r\n")
            return
        c.sendall(
            b"HTTP/1.0 200 OK\r\nCache-Control: no-cache\r\nConnection: close\r\n"
            b"Content-Type: multipart/x-mixed-replace; boundary=" + BOUNDARY + b"\r\n\r\n"
        )
        last = 0  # the newest frame at once (its stamp tells how old it is), then each new one
        while self._running.is_set():
            last, jpeg, stamp = self._wait_frame(last)
            if jpeg is None:
                continue
            c.sendall(
                b"--"
                + BOUNDARY
                + b"\r\nContent-Type: image/jpeg\r\n"
                + stamp
                + b"Content-Length: "
                + str(len(jpeg)).encode()
                + b"\r\n\r\n"
                + jpeg
                + b"\r\n"
            )

    def stop(self, join_timeout: float = 2.0) -> None:
        self._running.clear()
        with self._frame:
            self._frame.notify_all()  # wake the streaming clients so they see the stop
        super().stop(join_timeout)


#: The camera process runs this much below the controller's priority (nice value above it).
NICE_BELOW_CONTROLLER = 10


def _stay_below(parent: int, offset: int = NICE_BELOW_CONTROLLER) -> None:
    """Give every thread of this process the nice value ``offset`` above the controller's.

    Checked again and again, not once: whoever raises the controller's priority (the episode's
    session renices its whole process group, this process included) would otherwise lift the
    renderer to the 500 Hz loop's level, where its frames (tens of ms of CPU each) made the loop
    miss its period on a 2-core host.
    """
    try:
        want = min(19, os.getpriority(os.PRIO_PROCESS, parent) + offset)
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return
    for tid in tids:
        try:
            if os.getpriority(os.PRIO_PROCESS, tid) != want:
                os.setpriority(os.PRIO_PROCESS, tid, want)
        except OSError:  # a thread that ended, or no permission to raise a priority
            pass


def _camera_main(
    cfg_dict: dict, host: str, port: int, shared: tuple, ready: object, stop: object
) -> None:  # pragma: no cover - runs in the child process
    import signal

    # the parent stops this process through ``stop``; dying on the process group's SIGTERM
    # while holding a shared lock would deadlock the parent
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("LP_NUM_THREADS", "1")  # Mesa's software rasteriser: leave a core free
    from tendtree.sim.config import CellConfig
    from tendtree.sim.scene import build

    cfg = CellConfig.from_dict(cfg_dict)
    model, _ = build(cfg)
    seq, qpos, mpos, mquat, cell_time = shared
    cam = cfg.camera

    def make() -> SnapshotRenderer:
        return SnapshotRenderer(
            model, "wrist_cam", cam.width, cam.height, cam.noise_px, cfg.seed + 7
        )

    stream = CameraStream(make, host, port, cam.rate_hz)
    last = -1
    stream.start()
    _stay_below(parent)  # the control loop has priority over pictures
    ready.set()  # type: ignore[attr-defined]
    checked = time.monotonic()
    try:
        while not stop.value and os.getppid() == parent:  # type: ignore[attr-defined]
            time.sleep(0.2 / cam.rate_hz)
            if time.monotonic() - checked > 0.5:
                checked = time.monotonic()
                _stay_below(parent)
            if seq.value != last:
                with seq.get_lock():
                    last = seq.value
                    snap = (
                        np.frombuffer(qpos.get_obj()).copy(),
                        np.frombuffer(mpos.get_obj()).copy(),
                        np.frombuffer(mquat.get_obj()).copy(),
                    )
                    t = float(cell_time.value)
                stream.offer(snap[0], snap[1].reshape(-1, 3), snap[2].reshape(-1, 4), t)
    finally:
        stream.stop()


class CameraProcess:
    """The camera stream of a cell in a child process, fed with state snapshots.

    Args:
        cfg_dict: the cell configuration as a dict (the child builds the same model from it).
        nq / nmocap: sizes of ``qpos`` and of the mocap arrays of the model.
        host / port: where the MJPEG server listens.
    """

    def __init__(
        self, cfg_dict: dict, nq: int, nmocap: int, host: str = "127.0.0.1", port: int = 8765
    ) -> None:
        ctx = mp.get_context("spawn")
        self.host, self.port = host, port
        self._seq = ctx.Value("l", 0)
        self._qpos = ctx.Array("d", max(nq, 1))
        self._mpos = ctx.Array("d", max(3 * nmocap, 1))
        self._mquat = ctx.Array("d", max(4 * nmocap, 1))
        self._cell_time = ctx.RawValue("d", float("nan"))  # written under the seq lock
        self._ready = ctx.Event()
        self._stop = ctx.RawValue("b", 0)  # lock-free: set by the parent, read by the child
        self._proc = ctx.Process(
            target=_camera_main,
            name="ursim-camera",
            daemon=True,
            args=(
                cfg_dict,
                host,
                port,
                (self._seq, self._qpos, self._mpos, self._mquat, self._cell_time),
                self._ready,
                self._stop,
            ),
        )

    def url(self) -> str:
        return f"http://{self.host}:{self.port}/stream.mjpg"

    def start(self, timeout: float = 60.0) -> None:
        """Start the child and wait until it listens (raises OSError when it does not)."""
        self._proc.start()
        if not self._ready.wait(timeout):
            self.stop()
            raise OSError(f"camera stream did not start on {self.host}:{self.port}")

    def offer(
        self, qpos: np.ndarray, mocap_pos: np.ndarray, mocap_quat: np.ndarray, cell_time: float
    ) -> None:
        """Publish the newest state and its cell time [s] (a few hundred doubles; called from
        the control loop)."""
        with self._seq.get_lock():
            self._cell_time.value = float(cell_time)
            self._qpos[:] = qpos.ravel().tolist()
            if mocap_pos.size:
                self._mpos[:] = mocap_pos.ravel().tolist()
                self._mquat[:] = mocap_quat.ravel().tolist()
            self._seq.value += 1

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.value = 1
        if self._proc.is_alive():
            self._proc.join(timeout)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(timeout)
