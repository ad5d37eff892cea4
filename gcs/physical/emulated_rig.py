"""The emulated "physical" rig of the demo: PX4-compatible vehicles plus a mocap system watching them.

`gcs up` starts it for the physical agents, by default as a child process
(`python -m gcs.physical.emulated_rig CONFIG_JSON`): its physics, PX4 behaviour and mocap
run on their own CPU and GIL, and talk to the server only over loopback UDP, as real
drones and a real mocap system would. `in_process` runs the same parts as threads of the
server (quicker to debug). Faults for tests and demos (radio link drop, uplink drop, mocap dropout) go
to the child as JSON lines on its stdin; the child exits when its stdin closes, so it never
outlives the server.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Sequence
from typing import Any

import numpy as np

from gcs.mocap.emulator import MocapEmulator, MocapEmulatorConfig
from gcs.px4_emulator.emulator import EmulatorConfig, VehicleEmulator

READY_PREFIX = "rig ready "


class RigParts:
    """The vehicle emulator and the mocap emulator (threads), in whichever process hosts them."""

    def __init__(
        self,
        emulator: EmulatorConfig,
        mocap: MocapEmulatorConfig,
        mocap_host: str,
        mocap_port: int,
        rigid_bodies: Sequence[str],
    ) -> None:
        self.vehicles = VehicleEmulator(emulator)
        self.rigid_bodies = list(rigid_bodies)
        self.mocap = MocapEmulator(self._poses, mocap_host, mocap_port, mocap)

    def _poses(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        with self.vehicles.lock:
            state = self.vehicles.simulator.state
            return [(n, state.position[i].copy(), state.quaternion[i].copy()) for i, n in enumerate(self.rigid_bodies)]

    def start(self) -> RigParts:
        self.vehicles.start()
        self.mocap.start()
        return self

    def control(self, request: dict[str, Any]) -> None:
        """Apply one fault request: {"op": "link_down" | "uplink_down", "index": i, "down": bool} or
        {"op": "mocap_dropout", "rigid_body": name, "on": bool}."""
        if request["op"] == "link_down":
            self.vehicles.set_link_down(int(request["index"]), bool(request["down"]))
        elif request["op"] == "uplink_down":
            self.vehicles.set_uplink_down(int(request["index"]), bool(request["down"]))
        elif request["op"] == "mocap_dropout":
            names = self.mocap.forced_dropouts
            if request["on"]:
                names.add(str(request["rigid_body"]))
            else:
                names.discard(str(request["rigid_body"]))
        else:
            raise ValueError(f"unknown rig request {request!r}")

    def close(self) -> None:
        self.mocap.close()
        self.vehicles.close()


class EmulatedRig:
    """Handle on a running rig (child process or threads).

    Args:
        emulator: vehicle emulator settings (count, GCS port, start positions, model).
        mocap: mocap emulator settings; poses go to (mocap_host, mocap_port).
        rigid_bodies: rigid-body name of each emulated vehicle.
        in_process: threads of this process instead of a child process.
    """

    def __init__(
        self,
        emulator: EmulatorConfig,
        mocap: MocapEmulatorConfig,
        mocap_host: str,
        mocap_port: int,
        rigid_bodies: Sequence[str],
        *,
        in_process: bool = False,
    ) -> None:
        self.in_process = in_process
        self.parts: RigParts | None = None
        self.process: subprocess.Popen[str] | None = None
        self._lock = threading.Lock()
        if in_process:
            self.parts = RigParts(emulator, mocap, mocap_host, mocap_port, rigid_bodies).start()
            return
        config = {
            "emulator": emulator.model_dump(),
            "mocap": mocap.model_dump(),
            "mocap_host": mocap_host,
            "mocap_port": mocap_port,
            "rigid_bodies": list(rigid_bodies),
        }
        self.process = subprocess.Popen(
            [sys.executable, "-m", "gcs.physical.emulated_rig", json.dumps(config)],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )

    @property
    def pid(self) -> int | None:
        return None if self.process is None else self.process.pid

    def _request(self, request: dict[str, Any]) -> None:
        if self.parts is not None:
            self.parts.control(request)
            return
        assert self.process is not None and self.process.stdin is not None
        with self._lock:
            self.process.stdin.write(json.dumps(request) + "\n")
            self.process.stdin.flush()

    def set_link_down(self, index: int, down: bool) -> None:
        """Cut (True) or restore (False) the radio link of emulated vehicle `index`: no heartbeats."""
        self._request({"op": "link_down", "index": index, "down": down})

    def set_uplink_down(self, index: int, down: bool) -> None:
        """Cut (True) or restore (False) the ground-to-vehicle direction only: telemetry still arrives,
        the offboard setpoints and commands do not (the vehicle's offboard-loss failsafe follows)."""
        self._request({"op": "uplink_down", "index": index, "down": down})

    def set_mocap_dropout(self, rigid_body: str, on: bool) -> None:
        """Hide (True) or show again (False) one rigid body from the emulated mocap system."""
        self._request({"op": "mocap_dropout", "rigid_body": rigid_body, "on": on})

    def kill(self) -> None:
        """Kill the child process at once (a crash of every vehicle; in-process: close the parts)."""
        if self.process is not None:
            self.process.send_signal(signal.SIGKILL)
            self.process.wait(5.0)
        elif self.parts is not None:
            self.parts.close()
            self.parts = None

    def close(self) -> None:
        if self.parts is not None:
            self.parts.close()
            self.parts = None
        if self.process is not None and self.process.poll() is None:
            assert self.process.stdin is not None
            try:
                self.process.stdin.close()  # the child exits on EOF
                self.process.wait(3.0)
            except (OSError, subprocess.TimeoutExpired):
                self.process.kill()
                self.process.wait(3.0)


def main(argv: list[str]) -> int:
    """Child-process entry: run the rig from a JSON config until stdin closes."""
    config = json.loads(argv[0])
    parts = RigParts(
        EmulatorConfig.model_validate(config["emulator"]),
        MocapEmulatorConfig.model_validate(config["mocap"]),
        config["mocap_host"],
        int(config["mocap_port"]),
        config["rigid_bodies"],
    ).start()
    print(READY_PREFIX + json.dumps({"ports": parts.vehicles.local_ports}), flush=True)
    try:
        for line in sys.stdin:
            if line.strip():
                try:
                    parts.control(json.loads(line))
                except (ValueError, KeyError) as error:
                    print(f"rig: bad request {line.strip()!r}: {error}", file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        parts.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
