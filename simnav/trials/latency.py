"""The latency model: a command computed from an image reaches the wheels only after the compute time.

This is what makes compute matter for safety: while the network thinks, the robot keeps driving on its
previous command. `trial.latency` chooses the compute time: `device` (the default) charges the tick's executed
work on a named computer (simnav.trials.device), the same on every host; `measured` takes this host's wall time,
`scaled` that times `latency_scale`, `fixed` a set delay and `none` no delay.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from simnav.agents.base import AgentStep
from simnav.config import SimnavConfig
from simnav.trials.device import DeviceProfile, load_device_profile, perception_stage, perception_stages
from simnav.types import Twist


class LatencyModel:
    """The delay between a tick's image and its command, as `cfg.trial` configures it.

    Raises (on construction):
        ConfigError: `trial.latency: device` with a profile that cannot be found or has no model for this
            run's perception.
    """

    def __init__(self, cfg: SimnavConfig) -> None:
        self.trial = cfg.trial
        self.profile: DeviceProfile | None = None
        self.stage = perception_stage(cfg)
        if self.trial.latency == "device":
            self.profile = load_device_profile(self.trial.device)
            # Resolved now, so a profile that models none of them fails at the start, not at a perceived tick.
            self.stage = self.profile.resolve(perception_stages(cfg))

    def delay_s(self, compute_s: float, step: AgentStep) -> float:
        """Simulated delay (s) of a tick whose agent took `compute_s` wall seconds to give `step`."""
        latency = self.trial.latency
        if latency == "none":
            return 0.0
        if latency == "fixed":
            return self.trial.latency_fixed_s
        if latency == "scaled":
            return compute_s * self.trial.latency_scale
        if self.profile is not None:
            return self.profile.tick_ms(self.stage, step) / 1e3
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
