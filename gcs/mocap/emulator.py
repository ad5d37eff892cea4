"""Mocap emulator: publishes the poses of emulated vehicles as a mocap system would.

It samples `poses()` (e.g. the PX4 emulator's true states) at `rate_hz`, adds Gaussian
position noise, delays each frame by `latency_s` and drops bodies during random
dropouts, then sends the UDP pose stream (`gcs.mocap.udp_stream`).
"""

from __future__ import annotations

import heapq
import socket
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np
from pydantic import Field

from gcs.mocap.udp_stream import encode_poses
from gcs.vehicle import StrictModel

PoseSampler = Callable[[], Sequence[tuple[str, np.ndarray, np.ndarray]]]


class MocapEmulatorConfig(StrictModel):
    rate_hz: float = Field(default=100.0, gt=0.0)
    noise_std_m: float = Field(default=0.0005, ge=0.0)
    """Position noise, standard deviation per axis [m]."""
    latency_s: float = Field(default=0.005, ge=0.0)
    dropout_probability: float = Field(default=0.0, ge=0.0, le=1.0)
    """Per frame and body, chance that a dropout starts."""
    dropout_duration_s: float = Field(default=0.5, gt=0.0)
    seed: int = 0


class MocapEmulator:
    """Sends emulated mocap frames to (host, port) from its own thread."""

    def __init__(self, poses: PoseSampler, host: str, port: int, config: MocapEmulatorConfig | None = None) -> None:
        self.config = config or MocapEmulatorConfig()
        self._poses = poses
        self._target = (host, port)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._rng = np.random.default_rng(self.config.seed)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._dropped_until: dict[str, float] = {}
        self.forced_dropouts: set[str] = set()
        """Bodies hidden until removed from this set (tests, demos)."""
        self.frames_sent = 0

    def start(self) -> MocapEmulator:
        self._thread = threading.Thread(target=self._run, name="mocap-emulator", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._socket.close()

    def _run(self) -> None:
        cfg = self.config
        period = 1.0 / cfg.rate_hz
        queue: list[tuple[float, int, bytes]] = []
        next_frame = time.monotonic()
        sequence = 0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_frame:
                next_frame += period
                visible = []
                for name, position, quaternion in self._poses():
                    if cfg.dropout_probability > 0 and self._rng.random() < cfg.dropout_probability:
                        self._dropped_until[name] = now + cfg.dropout_duration_s
                    if name in self.forced_dropouts or self._dropped_until.get(name, 0.0) > now:
                        continue
                    noisy = np.asarray(position, dtype=float) + self._rng.normal(0.0, cfg.noise_std_m, 3)
                    visible.append((name, noisy, np.asarray(quaternion, dtype=float)))
                heapq.heappush(queue, (now + cfg.latency_s, sequence, encode_poses(now, visible)))
                sequence += 1
            while queue and queue[0][0] <= now:
                _, _, data = heapq.heappop(queue)
                self._socket.sendto(data, self._target)
                self.frames_sent += 1
            wake = min(next_frame, queue[0][0] if queue else next_frame)
            time.sleep(max(0.0, wake - time.monotonic()))
