"""World configuration: frozen dataclasses with the defaults every run starts from."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from atglab.objects import DEFAULT_OBJECT, get_object
from transform.tactile import GraspThresholds


@dataclass(frozen=True)
class NoiseConfig:
    """Execution and sensor noise. `enabled=False` turns every source off at once."""

    enabled: bool = True
    # Execution: the base's odometry slips in proportion to the arc it travels, and its final
    # heading is off by a small random angle.
    orbit_slip_per_rad: float = 0.02  # std of the orbit-angle error per radian travelled
    orbit_slip_min: float = 0.01  # rad, std floor so a short orbit is still uncertain
    radius_error: float = 0.01  # m, std of the radial error
    heading_error: float = math.radians(1.0)  # rad, std
    # Sensors.
    pixel_noise: float = 2.0  # std of additive RGB noise, in 8-bit levels
    depth_noise_a: float = 0.001  # m, depth std = a + b * z^2 (structured-light sensors)
    depth_noise_b: float = 0.0025  # 1/m
    force_noise: float = 0.1  # N, std per axis
    torque_noise: float = 0.005  # N m, std per axis

    def __post_init__(self) -> None:
        for name in (
            "orbit_slip_per_rad",
            "orbit_slip_min",
            "radius_error",
            "heading_error",
            "pixel_noise",
            "depth_noise_a",
            "depth_noise_b",
            "force_noise",
            "torque_noise",
        ):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"noise.{name} must be finite and >= 0, got {value!r}")


@dataclass(frozen=True)
class CubeConfig:
    """What the robot assumes about the object, and where a trial places it.

    The physical body (extents, mass, friction, tag layout) is the catalogue entry
    `WorldConfig.object` (atglab/objects.toml); `size` is the robot's prior: the edge perception
    and the grasp controller assume, the ARcube's, whatever object is really there.
    """

    size: float = 0.29  # m, edge length the robot assumes
    tag_size: float = 0.20  # m, side of the tag's black square; the white margin is the rest
    # A trial places the cube this far in front of the robot, +/- jitter, at a uniform random yaw.
    distance: float = 1.0
    position_jitter: float = 0.10


@dataclass(frozen=True)
class CameraConfig:
    width: int = 640
    height: int = 480
    fovy_deg: float = 45.0  # Asus Xtion Pro Live: ~58 x 45 degrees at 640x480
    height_m: float = 0.85  # camera height above the floor
    shadows: bool = False  # ~8x slower on a software renderer


@dataclass(frozen=True)
class ControlConfig:
    timestep: float = 0.005  # s
    # Physics steps per control update (100 Hz): the actuators servo in between. The squeeze's
    # force control still runs every step.
    control_period: int = 2
    orbit_radius: float = 1.0  # m
    orbit_gain: float = 8.0  # kappa for ORBIT, 1/s
    base_max_speed: float = 4.0  # m/s
    base_max_turn: float = 8.0  # rad/s
    orbit_tol_pos: float = 0.01  # m
    orbit_tol_angle: float = math.radians(0.5)
    orbit_timeout: float = 3.0  # s of simulated time
    # GRASP: the base stands this far behind the grasp centre (in the heading direction).
    reach_distance: float = 0.50
    # m, the least distance from the perceived centre to the base's centre for a grasp: the
    # chassis (radius 0.20) clears the widest catalogue object seen corner-on (the ARslab,
    # 0.289 m) with 1 cm to spare, whatever the object is.
    base_standoff: float = 0.50
    base_gain: float = 8.0
    base_tol: float = 0.005  # m
    contact_force: float = 1.0  # N, a hand touches something above this
    arm_gain: float = 1.0  # kappa: q_ref = q + kappa J# dx, so the servo stiffness sets the rest
    arm_tol: float = 0.01  # m
    # m, grasp centre to each open hand's centre before the squeeze. The robot is not told the
    # object, so the hands open for the widest catalogue object seen corner-on (the ARslab's
    # 0.29 x 0.50 reaches 0.289 m from its centre) at |rho_y| = 0.05 with a hand radius and
    # 2 cm to spare; tests/test_grasp.py checks it against every catalogue entry.
    open_half_width: float = 0.40
    # Guarded approach: each hand closes at this speed until its wrist F/T sensor reads contact
    # (contact_force), then holds touch_force until the other hand touches too; a hand that
    # closes to hand_gap_min from the other without touching anything fails the grasp.
    approach_speed: float = 0.10  # m/s
    touch_force: float = 1.5  # N
    hand_gap_min: float = 0.02  # m between the two hands' surfaces
    # Then both hands squeeze towards one common force target that ramps up at squeeze_ramp, so
    # the two forces on the object stay equal and opposite while they grow.
    squeeze_ramp: float = 50.0  # N/s
    # m, how far the hands may close together after both touch: a rigid object gives a few mm
    # at F*; more means it is slipping out from between them, and the grasp fails.
    squeeze_travel: float = 0.01
    open_speed: float = 0.20  # m/s, hands opening after a grasp (RELEASE or a failed GRASP)
    squeeze_speed: float = 0.25  # m/s
    squeeze_force: float = 15.0  # N, target compressive force per hand
    squeeze_gain: float = 0.02  # m/s per N of force error
    squeeze_tol: float = 1.0  # N, each hand within this of the target force
    # A squeeze stops as failed when a contact force is more than ~35 degrees off the squeeze axis.
    squeeze_cos_min: float = 0.8
    grasp_timeout: float = 3.0  # s of simulated time per phase
    settle_time: float = 0.1  # s the world runs after an action before it is observed

    def __post_init__(self) -> None:
        if isinstance(self.control_period, bool) or not (
            isinstance(self.control_period, int) and self.control_period >= 1
        ):
            raise ValueError(
                f"control.control_period must be an int >= 1, got {self.control_period!r}"
            )


@dataclass(frozen=True)
class LiftConfig:
    """LIFT and PLACE (collect/lift.py): the held object raised, turned and set down.

    The arms have no wrist: a hand's spin about the hands' axis is its forearm's angle, so the
    turn a PLACE can make is bounded by where the forearms reach (docs/world.md, PLACE).
    """

    # m the object is raised: its bottom then clears the floor by a third of its height, room
    # to turn it before it is set down.
    height: float = 0.10
    speed: float = 0.10  # m/s, the hands' centre while lifting or lowering
    turn_rate: float = 0.5  # rad/s, the forearms' angle while turning
    # rad, the turns the forearms can make and still hold the object clear of the chassis: a
    # PLACE turns by psi clipped to this range (negative: the top towards the robot).
    turn_min: float = -0.96
    turn_max: float = 0.35
    # m between the set-down object's lowest point (the robot's prior) and the floor.
    clearance: float = 0.005
    # MuJoCo's soft contacts let a carried object creep out of the squeeze (~1 cm/s down and
    # ~20 deg/s about the hands' axis for the cube); its no-slip solver, run only while the
    # hands carry the object, holds it. 0 would leave the creep.
    noslip_iterations: int = 10
    hold_time: float = 0.5  # s the lifted object is held before the lift is judged
    release_gap: float = 0.05  # m each hand opens by to let the set-down object go
    rest_time: float = 0.5  # s a released object is left to come to rest before the retreat

    def __post_init__(self) -> None:
        limits = {
            "height": (0.02, 0.15),
            "speed": (0.01, 0.5),
            "turn_rate": (0.05, 2.0),
            "turn_min": (-math.pi / 2, 0.0),
            "turn_max": (0.0, math.pi / 2),
            "clearance": (0.0, 0.05),
            "noslip_iterations": (0, 100),
            "hold_time": (0.0, 5.0),
            "release_gap": (0.01, 0.2),
            "rest_time": (0.0, 5.0),
        }
        for name, (low, high) in limits.items():
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and low <= value <= high):
                raise ValueError(f"lift.{name} must be in [{low:g}, {high:g}], got {value!r}")

    def turn(self, psi: float) -> float:
        """The turn a PLACE(psi) makes: psi clipped to the forearms' reach."""
        return min(max(psi, self.turn_min), self.turn_max)


@dataclass(frozen=True)
class WorldConfig:
    cube: CubeConfig = field(default_factory=CubeConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    lift: LiftConfig = field(default_factory=LiftConfig)
    grasp_thresholds: GraspThresholds = field(default_factory=GraspThresholds)
    # GRASP parameter box: rho = (x, y, z) about the perceived centre, robot heading frame.
    # y stays within the hand clearance, so an open hand never starts inside a face-on cube; z
    # stops 6.5 cm above the floor: at z = -0.10 a near grasp (x = -0.10) on a cube seen
    # corner-on tipped it over (measured on 3 seeds), which a robot exploring must not do.
    grasp_low: tuple[float, float, float] = (-0.10, -0.05, -0.08)
    grasp_high: tuple[float, float, float] = (0.10, 0.05, 0.20)
    # The object in front of the robot: a name in the catalogue (atglab/objects.toml, or the TOML
    # file `catalogue` names when it is not empty).
    object: str = DEFAULT_OBJECT
    catalogue: str = ""

    def __post_init__(self) -> None:
        get_object(self.object, self.catalogue or None)  # an unknown name or a bad file fails here
