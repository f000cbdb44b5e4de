"""The latency model: a command computed from an image reaches the wheels only after the compute time.

This is what makes compute matter for safety: while the network thinks, the robot keeps driving on its
previous command.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from simnav.config import TrialConfig
from simnav.types import Twist


def command_delay_s(cfg: TrialConfig, compute_s: float) -> float:
    """Simulated delay (s) between the image and its command for a tick whose compute took `compute_s` (wall s)."""
    if cfg.latency == "none":
        return 0.0
    if cfg.latency == "fixed":
        return cfg.latency_fixed_s
    if cfg.latency == "scaled":
        return compute_s * cfg.latency_scale
    return compute_s


@dataclass
class CommandSchedule:
    """Commands waiting to take effect, in order of their release times (simulated seconds).

    `active` is the command the wheels follow now: the latest one whose release time has passed.
    """

    active: Twist = field(default_factory=Twist)
    _pending: list[tuple[float, Twist]] = field(default_factory=list)

    def submit(self, release_time_s: float, twist: Twist) -> None:
        """Queue `twist` to take effect at `release_time_s`."""
        self._pending.append((release_time_s, twist))
        self._pending.sort(key=lambda item: item[0])

    def advance(self, now_s: float) -> Twist:
        """Release every command due by `now_s` and return the one in effect."""
        while self._pending and self._pending[0][0] <= now_s + 1e-12:
            self.active = self._pending.pop(0)[1]
        return self.active
