"""The robot's body, stated once: the Jackal's size, wheels, masses and hardware limits.

Who reads it:
- the robot model (`simnav.sim.robot`): the URDF it writes and the wheel speeds of its skid-steer drive;
- the costmaps (`simnav.mapping.costmap`): the planning footprint is this outline grown by the planner's own
  `costmap.footprint_padding_m`; the DWA planner and the global planner see the body through that footprint;
- the trial's safety metric (`simnav.trials.loop`): ground-truth clearance from the outline itself, never a
  planner's padding, so tuning the planner cannot change what counts as safe;
- the shortest feasible path of SPL (`simnav.trials.shortest_path`) and the dataset's pose sampling
  (`simnav.data.sampling`);
- the config bounds of the velocity and acceleration limits (`RobotConfig`, `DwaConfig`).

Frames: the robot frame has its origin on the ground under the centre of the chassis, x forward, y left, z up.
Lengths in metres, masses in kg, inertias in kg m^2 about the link's centre of mass.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class HardwareLimits:
    """The Jackal's controller limits (jackal_control, docs/references.md [Jackal]).

    The simulated drive (`RobotConfig`) and the planner (`DwaConfig`) may be set anywhere up to these.
    """

    max_v_mps: float = 2.0
    max_w_radps: float = 4.0
    max_acc_mps2: float = 20.0
    max_alpha_radps2: float = 25.0


@dataclass(frozen=True)
class RobotBody:
    """Dimensions, masses and limits of the Jackal (jackal_description, docs/references.md [Jackal]).

    The outline (`length_m` x `width_m`) is the outer size with bumpers and fenders, 0.51 x 0.43 m, centred on the
    robot frame origin: the fender meshes span x +-0.2553 m and y +-0.215 m (the vendor quotes 508 x 430 mm).
    Bumpers and fenders are visual in the URDF (the chassis box and the wheels collide), but they are the robot's
    outer edge, so clearance and footprints count from them.
    """

    chassis_size_m: tuple[float, float, float] = (0.420, 0.310, 0.184)
    chassis_mass_kg: float = 16.523
    chassis_com_m: tuple[float, float, float] = (0.012, 0.002, 0.067)
    chassis_inertia: tuple[float, float, float] = (0.3136, 0.3922, 0.4485)
    wheel_radius_m: float = 0.098
    wheel_width_m: float = 0.040
    wheel_mass_kg: float = 0.477
    wheelbase_m: float = 0.262
    track_m: float = 0.376
    wheel_vertical_offset_m: float = 0.0345
    fender_half_length_m: float = 0.255
    fender_half_width_m: float = 0.215
    limits: HardwareLimits = HardwareLimits()

    @property
    def length_m(self) -> float:
        """Outer extent along robot x, bumpers included (m)."""
        return 2 * self.fender_half_length_m

    @property
    def width_m(self) -> float:
        """Outer extent along robot y, fenders included (m)."""
        return 2 * self.fender_half_width_m

    @property
    def base_height_m(self) -> float:
        """Height of the URDF base link (chassis bottom) above the ground when the wheels touch it (m)."""
        return self.wheel_radius_m - self.wheel_vertical_offset_m

    @property
    def total_mass_kg(self) -> float:
        """Chassis plus four wheels (kg)."""
        return self.chassis_mass_kg + 4 * self.wheel_mass_kg

    @property
    def wheel_inertia(self) -> tuple[float, float, float]:
        """(ixx, iyy, izz) of a solid cylinder wheel whose axis is the link's y axis (kg m^2)."""
        r, h, m = self.wheel_radius_m, self.wheel_width_m, self.wheel_mass_kg
        radial = m * (3 * r * r + h * h) / 12.0
        return (radial, 0.5 * m * r * r, radial)

    def wheel_positions(self) -> dict[str, tuple[float, float, float]]:
        """Wheel joint origins in the base link frame (m), keyed by joint name."""
        x, y, z = self.wheelbase_m / 2, self.track_m / 2, self.wheel_vertical_offset_m
        return {"front_left_wheel": (x, y, z), "rear_left_wheel": (-x, y, z),
                "front_right_wheel": (x, -y, z), "rear_right_wheel": (-x, -y, z)}


#: The robot every simnav component models.
JACKAL = RobotBody()
