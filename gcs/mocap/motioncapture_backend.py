"""Vicon, OptiTrack, Qualisys and VRPN through the `motioncapture` library (DESIGN §9).

`motioncapture.connect` blocks while no server answers (vicon, optitrack), so it runs in a
worker thread with a timeout; frames are read with `waitForNextFrame()` in the source's
thread. The library's frames use its system's world frame; configure the mocap system to
publish z up (ENU-like) world coordinates.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from gcs.mocap.base import MocapPose, MocapSource


class MotionCaptureSource(MocapSource):
    """Poses from a motioncapture backend.

    Args:
        kind: "vicon", "optitrack", "qualisys", "vrpn" or "mock".
        hostname: the mocap server.
        connect_timeout_s: give up connecting after this long [s] (`start` raises TimeoutError).
        options: further string options passed to `motioncapture.connect`.
    """

    def __init__(
        self,
        kind: str,
        hostname: str = "",
        *,
        connect_timeout_s: float = 5.0,
        options: dict[str, str] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__()
        self.kind = kind
        self._options = {**({"hostname": hostname} if hostname else {}), **(options or {})}
        self.connect_timeout_s = connect_timeout_s
        self._clock = clock
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._connection: Any = None
        self.frames = 0

    def start(self) -> None:
        import motioncapture

        result: dict[str, Any] = {}

        def connect() -> None:
            try:
                result["connection"] = motioncapture.connect(self.kind, self._options)
            except Exception as error:  # the library raises RuntimeError subclasses per backend
                result["error"] = error

        worker = threading.Thread(target=connect, name=f"mocap-connect-{self.kind}", daemon=True)
        worker.start()
        worker.join(self.connect_timeout_s)
        if worker.is_alive():
            raise TimeoutError(f"motioncapture {self.kind!r}: no server answered within {self.connect_timeout_s} s")
        if "error" in result:
            raise ConnectionError(f"motioncapture {self.kind!r}: {result['error']}") from result["error"]
        self._connection = result["connection"]
        self._thread = threading.Thread(target=self._run, name=f"mocap-{self.kind}", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        while not self._stop.is_set():
            self._connection.waitForNextFrame()
            now = self._clock()
            self.frames += 1
            for name, body in self._connection.rigidBodies.items():
                r = body.rotation
                quaternion = np.array([r.w, r.x, r.y, r.z], dtype=float)
                self._publish(MocapPose(str(name), np.asarray(body.position, dtype=float), quaternion, now))
