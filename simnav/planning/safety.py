"""Stop on stale perception: how old the newest perception may be before the planner brakes the robot to a stop.

The costmap keeps what perception last saw; a robot that keeps driving on it after perception has stopped
delivering (a hung backend, a dead camera) drives blind. move_base has the same guard: an observation source
that has not updated within its `expected_update_rate` makes the costmap "not current", and move_base then
refuses to command the base and sends zero velocity (costmap_2d ObservationBuffer::isCurrent, move_base's
"Sensor data is out of date"). Here the DWA planner brakes to a stop at its acceleration limits
(`DwaPlanner.plan(..., perception_age_s=...)`) once the newest perceived frame is older than
`dwa.max_perception_age_s`, and drives on as soon as a new frame is perceived.

The early-exit policies skip perception ticks on purpose (the planner runs on the map meanwhile), so the age must
be longer than the longest skip they plan: `EarlyExitConfig.longest_skip_ticks()` control periods. The default
(`dwa.max_perception_age_s: null`) is that skip plus STALE_MARGIN_S; with the default `paper` policy, which
perceives every tick, it is 1.0 s, with `motion` (5 ticks at 10 Hz) 1.5 s.
"""

from __future__ import annotations

from simnav.config import SimnavConfig
from simnav.errors import ConfigError

#: Margin over the longest planned skip before perception counts as stale (s). The age is measured at each
#: planning tick from the frame of the last perceived tick, and the trial loop drops the ticks that fall while
#: the agent is still busy (the latency model), so a perceived tick that took its latency pushes the next
#: planning tick later by up to that latency: one second covers the slowest perception measured here (0.63 s a
#: frame on two oversubscribed cores, simnav.experiments). At the default dwa.max_v_mps of 0.5 m/s it is 0.5 m of
#: travel on an old map, about the robot's footprint length.
STALE_MARGIN_S = 1.0


def max_perception_age_s(cfg: SimnavConfig) -> float:
    """The perception age (s) beyond which the planner brakes to a stop: `dwa.max_perception_age_s` or its default.

    Raises:
        ConfigError: `dwa.max_perception_age_s` is set no longer than the skips the early-exit policy plans,
            which would stop the robot on every planned skip.
    """
    skip_s = cfg.early_exit.longest_skip_ticks() / cfg.trial.control_rate_hz
    age = cfg.dwa.max_perception_age_s
    if age is None:
        return skip_s + STALE_MARGIN_S
    if age <= skip_s:
        raise ConfigError(f"dwa.max_perception_age_s {age:g} s: the early-exit policy {cfg.early_exit.policy} "
                          f"skips up to {cfg.early_exit.longest_skip_ticks()} perception ticks ({skip_s:g} s at "
                          f"{cfg.trial.control_rate_hz:g} Hz) on purpose; set it above {skip_s:g} s or leave it "
                          "null for the default")
    return age
