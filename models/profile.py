"""Robot profiles: everything robot-specific in one frozen record per robot (one module per robot in models/).

A profile says what the walker may ask of the robot (step limits, reach, swing settings) and, for a full-body
humanoid, how it is built (URDF, links, soles, contact geometry, stance) and controlled (joint PD gains from a
natural frequency and a damping ratio, whole-body settings). `models.robots` discovers every module of this
package that defines `PROFILE`: adding a robot is adding one module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from controller.footsteps import StepLimits
from controller.types import WbcParams


@dataclass(frozen=True)
class JointGroup:
    """PD gains and armature of the joints whose name matches `pattern` (re.search), derived as mjlab does:
    the joint's rotor (armature) on its position actuator is a second-order system of natural frequency wn and
    damping ratio zeta, so kp = armature wn^2 and kv = 2 zeta armature wn. The link inertia adds to the
    armature on the real joint: its true frequency is lower and its discrete-time stability bound (wn dt < 2
    with stiffness explicit) is met with more margin (tests/test_models.py checks it on every joint)."""

    pattern: str
    natural_frequency: float  # [rad/s] wn of the armature alone
    damping_ratio: float  # [-] zeta of the armature alone
    armature: float  # [kg m^2] reflected rotor inertia added to the joint

    @property
    def kp(self) -> float:
        """[N m/rad]"""
        return self.armature * self.natural_frequency ** 2

    @property
    def kv(self) -> float:
        """[N m s/rad]"""
        return 2.0 * self.damping_ratio * self.armature * self.natural_frequency

    def __post_init__(self):
        for name in ("natural_frequency", "damping_ratio", "armature"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"JointGroup {self.pattern!r}: {name} must be finite and > 0 (got {value!r})")


@dataclass(frozen=True)
class GaitSettings:
    """What the walker takes from the robot (the rest of controller.types.WalkParams comes from the scenario)."""

    reach: float  # [m] farthest landing point from the pivot foot (explicit steps, modified landings)
    swing_clearance: float = 0.02  # [m] h over the highest ground under the swing sole, unless a scenario sets it
    landing_by_contact: bool = False  # touchdown (contact) ends the step, not the clock (needs contact sensing)
    touchdown_depth: float = 0.0  # [m] the swing path ends this far below the landing point: touch down early
    swing_approach_height: float = 0.0  # [m] the swing's final approach within this height of the landing ...
    swing_approach_factor: float = 1.0  # ... is crossed this many times slower in the tractor's s (1: off)
    swing_approach_factor_over_edges: float | None = None  # ... over a terrain edge or a height change (None: same)
    swing_tow_clearance: bool = False  # raise the swing path until the predicted towed foot clears terrain edges
    min_swing_duration: float = 0.2  # [s] a lift-off later than T minus this delays the landing
    max_swing_speed: float = math.inf  # [m/s] as does one leaving less than the swing path's length / this
    lift_off_wait: float = 0.0  # [s] at most this long, lift-off also waits for the leaving foot measured unloaded
    lift_off_unloaded_time: float = 0.0  # [s] ... measured unloaded this long without a break (0: one tick)
    saturated_lift_off: float = math.inf  # [s] a double support whose law stays saturated this long lifts off at once
    first_step_extra: float = 0.0  # [s] added to the first step's T (narrow soles: the CP reaches the pivot late)
    touchdown_lead: float = 0.0  # [s] the law's horizon ends this long before the swing's T (early touchdown)
    touchdown_lead_predicted: bool = False  # instead: from the towed foot predicted at each lift-off
    touchdown_lead_window: int = 0  # [steps] ... corrected by the median timing error of the last this many level
    modify_landing: bool = True  # move the landing point when no duration extension keeps the ZMP inside
    modify_landing_deadband: float = 0.0  # [m] only when the desired ZMP is this far outside the support
    modify_landing_min_time: float = 0.0  # [s] none starts with less time than this left (one under way goes on)
    modify_landing_rate: float = math.inf  # [m/s] the most the landing point moves per second
    modify_landing_tread_margin: float = 0.0  # [m] a modified sole stays this far inside its tread's edges
    shift_plan_with_landing: bool = False  # the steps after a modified landing move with it (stance width kept)
    zmp_margin: float = 0.0  # [m] the law's support polygons are the soles shrunk by this on every side
    shorten_steps: bool = False  # land sooner when the modified landing is out of reach (step timing); never
    # sooner than the swing foot gets there at max_swing_speed
    cp_offset: bool = False  # aim the law at the periodic-gait capture point toward the next step
    transfer_time: float = 0.0  # [s] the law's target is reached this long after touchdown (load transfer)
    com_filter_rate: float = 0.0  # [1/s] complementary filter of the measured COM (controller.estimator); 0: off


@dataclass(frozen=True)
class Profile:
    """A walker's limits: the point mass has only these."""

    name: str
    steps: StepLimits  # online footstep allocation
    gait: GaitSettings

    @property
    def is_full_body(self) -> bool:
        return False


@dataclass(frozen=True)
class RobotProfile(Profile):
    """A full-body humanoid. Pairs are (left, right); lengths in the ankle frame (x forward, z up)."""

    urdf: str  # path relative to models.robots.robots_dir()
    base_link: str  # floating base (gets the MuJoCo freejoint)
    ankle_links: tuple[str, str]  # links carrying the soles
    shin_links: tuple[str, str]  # links between knee and ankle (get a collision capsule)
    trunk_link: str  # the `trunk` frame is attached here, at its origin
    sole_size: tuple[float, float]  # (length, width) [m] of the rectangular contact sole
    sole_depth: float  # [m] sole plane below the ankle frame origin
    sole_offset_x: float  # [m] sole centre forward of the ankle frame origin
    sole_thickness: float  # [m] of the sole box (its bottom face is the sole plane)
    foot_box: tuple[float, float, float, float]  # (x_heel, x_toe, half_width, z_top) [m]: toe/heel strikes
    shin_radius: float  # [m] of the shin capsule (knee origin to ankle origin)
    com_height: float  # [m] nominal standing COM height above the sole plane
    stance_width: float  # [m] nominal lateral distance between the two sole centres
    joint_groups: tuple[JointGroup, ...]  # the first matching group applies to a joint
    wbc: WbcParams = WbcParams()
    posture: dict[str, float] = field(default_factory=dict)  # default joint angles [rad]; others 0

    @property
    def is_full_body(self) -> bool:
        return True
