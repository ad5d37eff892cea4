"""A simple UDP pose stream (our wire format) and its receiver.

Wire format: one UTF-8 JSON object per datagram,
`{"t": <sender time [s]>, "bodies": [{"name": str, "p": [x, y, z], "q": [w, x, y, z]}, ...]}`
with positions in metres, ENU world, and quaternions body(FLU)->world. Malformed
datagrams are counted and skipped.
"""

from __future__ import annotations

import json
import select
import socket
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from gcs.mocap.base import MocapPose, MocapSource

_POLL_S = 0.1


def encode_poses(time_s: float, poses: Sequence[tuple[str, np.ndarray, np.ndarray]]) -> bytes:
    """A datagram of (name, position [m; ENU] (3,), quaternion wxyz (4,)) poses."""
    bodies = [{"name": n, "p": [float(v) for v in p], "q": [float(v) for v in q]} for n, p, q in poses]
    return json.dumps({"t": float(time_s), "bodies": bodies}, separators=(",", ":")).encode()


def decode_poses(data: bytes, receive_time_s: float) -> list[MocapPose]:
    """Poses of one datagram; raises ValueError if it is not the wire format."""
    try:
        message = json.loads(data.decode())
        poses = []
        for body in message["bodies"]:
            position = np.asarray(body["p"], dtype=float)
            quaternion = np.asarray(body["q"], dtype=float)
            if position.shape != (3,) or quaternion.shape != (4,) or not np.all(np.isfinite(position)):
                raise ValueError("bad pose shape or values")
            quaternion = quaternion / np.linalg.norm(quaternion)
            poses.append(MocapPose(str(body["name"]), position, quaternion, receive_time_s))
        return poses
    except (KeyError, TypeError, UnicodeDecodeError, json.JSONDecodeError, ZeroDivisionError) as error:
        raise ValueError(f"not a pose datagram: {error}") from error


class UdpPoseSource(MocapSource):
    """Receives the UDP pose stream on (host, port); port 0 picks a free port (see `port`)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__()
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.bind((host, port))
        self._clock = clock
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.malformed = 0
        self.received = 0

    @property
    def port(self) -> int:
        return int(self._socket.getsockname()[1])

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="mocap-udp", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._socket.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._socket], [], [], _POLL_S)
            if not ready:
                continue
            data, _ = self._socket.recvfrom(65_535)
            try:
                poses = decode_poses(data, self._clock())
            except ValueError:
                self.malformed += 1
                continue
            self.received += 1
            for pose in poses:
                self._publish(pose)
