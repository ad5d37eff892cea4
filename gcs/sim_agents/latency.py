"""Pure command delay (DESIGN §7 latency) as a ring buffer with a per-agent delay in steps."""

from __future__ import annotations

import numpy as np


class DelayLine:
    """Delays rows of a (N, width) command array by a per-agent whole number of steps.

    The delay of agent i is round(delay_s[i] / dt) steps; agents with zero delay pass
    through. Before the first command arrives there is nothing older to give, so the first
    command pushed fills the whole history (the vehicle starts on it, delayed by nothing).
    """

    def __init__(self, delay_s: np.ndarray, dt: float, width: int) -> None:
        delay_s = np.asarray(delay_s, dtype=float)
        if np.any(delay_s < 0.0):
            raise ValueError("latency delays must be >= 0 s")
        self.delay_steps = np.rint(delay_s / dt).astype(np.int64)
        self.length = int(self.delay_steps.max(initial=0)) + 1
        self._agents = np.arange(delay_s.shape[0])
        self._buffer = np.zeros((self.length, delay_s.shape[0], width))
        self._head = 0
        self._primed = False

    @property
    def active(self) -> bool:
        """True when some agent has a nonzero delay."""
        return self.length > 1

    def reset(self) -> None:
        """Forget the history (the next push fills it again)."""
        self._primed = False
        self._head = 0

    def push(self, row: np.ndarray) -> np.ndarray:
        """Store this step's commands (N, width) and return each agent's delayed command (N, width)."""
        if not self._primed:
            self._buffer[:] = row
            self._primed = True
        self._buffer[self._head] = row
        out = self._buffer[(self._head - self.delay_steps) % self.length, self._agents]
        self._head = (self._head + 1) % self.length
        return out
