"""The data that crosses the controller / plant interface, once per tick (plain numpy).

One controller, many plants: a plant (the point-mass COM-ZMP model, the MuJoCo humanoid) fills an `Estimate`
each tick; the controller answers with a `Command`. World frame, SI units throughout.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from controller.support import Side, SoleShape, SupportRegion


class Phase(enum.Enum):
    """The walker's states (lipm_walking_controller's DoubleSupport / SingleSupport / Standing)."""

    DOUBLE_SUPPORT = "double_support"  # both feet down, the desired ZMP travels into the pivot sole
    SINGLE_SUPPORT = "single_support"  # the swing foot is towed to its landing point
    SETTLE = "settle"  # the plan is done: capture point to the middle of both soles, at rest

    __hash__ = object.__hash__  # as Side: members are singletons, dict lookups stay cheap

    @property
    def index(self) -> int:
        """Position in PHASES (the trace stores phases as this integer)."""
        return _PHASE_INDEX[self]


PHASES = tuple(Phase)
_PHASE_INDEX = {phase: i for i, phase in enumerate(PHASES)}


class ControllerError(Exception):
    """The controller cannot continue from the measured state (a falling robot: COM below the pivot sole, an
    infeasible whole-body reference). The loop ends the run as a fall; any other exception is a bug."""
def wrap_angle(a: float) -> float:
    """[rad] a wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def mid_angle(a: float, b: float) -> float:
    """[rad] the heading midway from a to b the short way round (3.1 and -3.1 give pi, not 0)."""
    return a + 0.5 * wrap_angle(b - a)


@dataclass(frozen=True)
class Footstep:
    """A planned landing: which foot, where its nominal point lands (world) [m], and its heading."""

    side: Side
    p_world: np.ndarray  # (3,)
    yaw: float = 0.0  # [rad] heading about z


@dataclass
class Estimate:
    """The measured state a plant reports at the start of a tick."""

    p_world_com: np.ndarray  # (3,) [m]
    v_world_com: np.ndarray  # (3,) [m/s]
    p_world_foot: dict[Side, np.ndarray]  # nominal foot points (3,) [m]
    v_world_foot: dict[Side, np.ndarray]  # (3,) [m/s]
    foot_contact: dict[Side, bool]
    a_world_com: np.ndarray | None = None  # (3,) [m/s^2]; only preview control needs it
    p_world_cop: np.ndarray | None = None  # (3,) [m] measured centre of pressure (actual ZMP)
    yaw_world_foot: dict[Side, float] = field(default_factory=lambda: {Side.LEFT: 0.0, Side.RIGHT: 0.0})  # [rad]


@dataclass
class Command:
    """What the controller asks of the plant for one tick."""

    zmp: np.ndarray  # (3,) desired ZMP [m]; z = height of the ZMP plane (pivot sole)
    com_acc: np.ndarray  # (3,) desired COM acceleration [m/s^2] (eqs. 1-2; z: 0)
    zeta: float  # [1/s]
    phase: Phase
    support: SupportRegion  # the support region in force
    swing_side: Side | None = None
    swing_p_ref: np.ndarray | None = None  # (3,) [m] swing-foot reference at the end of the tick
    swing_v_ref: np.ndarray | None = None  # (3,) [m/s]
    swing_a_ref: np.ndarray | None = None  # (3,) [m/s^2]
    swing_yaw_ref: float | None = None  # [rad] swing-foot heading at the end of the tick
    tractor_point: np.ndarray | None = None  # (3,) [m]
    landing_target: np.ndarray | None = None  # (3,) [m] current step's desired landing point
    remaining_time: float = 0.0  # [s] T


class EventKind(enum.Enum):
    """What happened; each kind formats its data into one line of text (`Event.text`)."""

    FOOTSTEP = "footstep"  # online allocation decided a landing: foot, at
    LIFT_OFF = "lift_off"  # foot, path (the swing path sampled, for the recording)
    LIFT_OFF_OVERDUE = "lift_off_overdue"  # waited [s]: the lift-off that follows did not wait for the ZMP
    LIFT_OFF_SATURATED = "lift_off_saturated"  # waited [s]: a saturated double support ended (saturated_lift_off)
    DOUBLE_SUPPORT_HELD = "double_support_held"  # outside [m]: the double support holds the capture point
    LANDING = "landing"  # foot, error, cp_error, extended
    EXTENSION = "extension"  # old_remaining, new_remaining, outside
    EXTENSION_FAILED = "extension_failed"  # outside (the first failure of a step only)
    LANDING_MODIFIED = "landing_modified"  # foot, old, new
    STEP_SHORTENED = "step_shortened"  # old_remaining, new_remaining, two_step (the landing was out of reach)
    EDGE_CONTACT = "edge_contact"  # geoms
    FALL = "fall"  # reason
    INTERRUPTED = "interrupted"  # signal

    __hash__ = object.__hash__


def _xyz(p) -> str:
    return "(" + ", ".join(f"{float(c):.3f}" for c in p) + ") m"


_EVENT_TEXT = {
    EventKind.FOOTSTEP: lambda d: (f"next foothold: {d['foot']} at {_xyz(d['at'])}"
                                   + (f", yaw {d['yaw']:.3f} rad" if d.get("yaw") else "")),
    EventKind.LIFT_OFF: lambda d: f"{d['foot']} foot lifted off",
    EventKind.LIFT_OFF_OVERDUE: lambda d: f"lift-off overdue after {d['waited']:.2f} s in double support: "
                                          "lifting without the desired ZMP in the pivot sole",
    EventKind.LIFT_OFF_SATURATED: lambda d: f"lift-off after {d['waited']:.2f} s in double support: the desired "
                                            "ZMP stayed outside both soles",
    EventKind.DOUBLE_SUPPORT_HELD: lambda d: (f"double support held: the desired ZMP was {d['outside'] * 1e3:.1f} mm "
                                              "outside both soles, the capture point inside them"),
    EventKind.LANDING: lambda d: (f"{d['foot']} foot landed: error {d['error'] * 1e3:.2f} mm, capture-point error "
                                  f"{d['cp_error'] * 1e3:.2f} mm" + (f", step extended by {d['extended'] * 1e3:.0f} "
                                                                     f"ms in all" if d["extended"] > 0 else "")),
    EventKind.EXTENSION: lambda d: (f"step extended by {(d['new_remaining'] - d['old_remaining']) * 1e3:.0f} ms "
                                    f"(ZMP was {d['outside'] * 1e3:.1f} mm outside)"),
    EventKind.EXTENSION_FAILED: lambda d: (f"no step duration puts the desired ZMP inside the support "
                                           f"({d['outside'] * 1e3:.1f} mm out)"),
    EventKind.LANDING_MODIFIED: lambda d: f"{d['foot']} landing moved from {_xyz(d['old'][:2])} to {_xyz(d['new'][:2])}",
    EventKind.STEP_SHORTENED: lambda d: (f"step shortened: {d['old_remaining'] * 1e3:.0f} ms left -> "
                                         f"{d['new_remaining'] * 1e3:.0f} ms " + (
                                             "(the capture point left the pivot sole outward: a two-step catch)"
                                             if d.get("two_step") else "(the landing it needed was out of reach)")),
    EventKind.EDGE_CONTACT: lambda d: f"edge contact: {', '.join(d['geoms'])}",
    EventKind.FALL: lambda d: f"fell: {d['reason']}",
    EventKind.INTERRUPTED: lambda d: f"interrupted by {d['signal']}",
}


@dataclass
class Event:
    """A step event, as data: the summary and the recording format it (`text`)."""

    tick: int
    kind: EventKind
    data: dict = field(default_factory=dict)

    @property
    def text(self) -> str:
        return _EVENT_TEXT[self.kind](self.data)


@dataclass
class Landing:
    foot: Side
    tick: int
    step_duration: float  # [s] T actually used, after any extension
    planned: np.ndarray  # (3,) [m]
    actual: np.ndarray  # (3,) [m]
    cp: np.ndarray  # (2,) [m] capture point at the landing instant
    planned_yaw: float = 0.0  # [rad]
    actual_yaw: float = 0.0  # [rad]

    @property
    def error(self) -> float:
        return float(np.linalg.norm(self.actual[:2] - self.planned[:2]))

    @property
    def yaw_error(self) -> float:
        """[rad] |actual - planned heading|, wrapped to [0, pi]."""
        return abs(wrap_angle(self.actual_yaw - self.planned_yaw))

    @property
    def cp_error(self) -> float:
        return float(np.linalg.norm(self.cp - self.planned[:2]))


@dataclass(frozen=True)
class WalkParams:
    """Step-level parameters [SI]; see the scenario format."""

    dt: float = 0.001  # [s]
    step_duration: float = 0.8  # [s] T
    swing_clearance: float = 0.02  # [m] h
    tractor_mass: float = 1.0  # [kg]
    tractor_alpha: float = 2.0 / 3.0
    sole: SoleShape = SoleShape(0.09, 0.06, 0.04)
    max_extension: float = 2.0  # [s] the most a step may be lengthened
    # [m] the law's support polygons are the soles shrunk by this on every side: a position-controlled foot whose
    # centre of pressure is asked for at its very edge rolls over it
    zmp_margin: float = 0.0
    settle_rate: float = 3.0  # [1/s] capture-point convergence rate at rest
    landing_by_contact: bool = False  # full body: touchdown (contact) ends the step, not the clock
    min_swing_duration: float = 0.2  # [s] a lift-off later than T - this delays the landing
    # [m/s] and so does one that leaves less than (swing path length) / this for the swing: a late lift-off on a
    # long step otherwise has the foot towed several times faster than in any step that lands where it aims
    # (inf: off)
    max_swing_speed: float = math.inf
    # [s] up to this long after a touchdown, lift-off also waits until the foot that leaves is measured unloaded
    # (its contact off): the desired ZMP on the pivot sole does not yet mean the weight is there (0: off)
    lift_off_wait: float = 0.0
    # [s] ... and the leaving foot must have been measured unloaded this long without a break: one tick of a
    # contact force that chatters as the other foot's touchdown settles is not the weight gone (0: one tick)
    lift_off_unloaded_time: float = 0.0
    # [s] a double support whose desired ZMP has stayed over modify_landing_deadband outside both soles this long
    # (after extension and landing modification) ends at once: standing, the law cannot have its ZMP, while in
    # the air the step can be timed and placed to catch the capture point (a push; inf: off). Foot-guided only:
    # the baselines keep their fixed timing.
    saturated_lift_off: float = math.inf
    modify_landing: bool = True  # move the landing point when no extension keeps the ZMP inside (pushes)
    max_step_length: float = 1.0  # [m] reach from the pivot foot for a modified landing point
    # Guards of the landing-point modification (defaults: none, the point mass's exact plant needs none). A real
    # robot's desired ZMP grazes the sole edge by millimetres, and early in a step the law's sensitivity to the
    # landing point is ~e^(zeta T)/2: a 2 mm excursion would move the landing centimetres.
    modify_landing_deadband: float = 0.0  # [m] the desired ZMP must be this far outside the support to move it
    # [s] no modification starts with less time than this left (too late to re-aim); one that modify_landing_rate
    # cut short goes on
    modify_landing_min_time: float = 0.0
    modify_landing_rate: float = math.inf  # [m/s] the most the landing point moves per second
    modify_landing_tread_margin: float = 0.0  # [m] a modified sole stays this far inside its tread's edges
    # the steps after a modified landing move with it: sideways (in that step's heading) always, along the heading
    # too on ground without edges; the next steps then keep their width and stride instead of pulling the body
    # back across the push
    shift_plan_with_landing: bool = False
    # Step timing: when the modified landing is beyond the leg's reach (max_step_length), land sooner, at the
    # latest time (not under modify_landing_min_time left) whose landing is within it: the capture point diverges
    # as e^(zeta t), so a quicker step needs a shorter one.
    shorten_steps: bool = False
    touchdown_depth: float = 0.0  # [m] the swing path ends this far below the landing point: touch down early
    # The swing's final approach, within this height [m] of the landing, counts this many times its length in the
    # tractor's s: crossed that many times slower, for a gentle touchdown (controller.tractor.ArcLengthPath)
    swing_approach_height: float = 0.0
    swing_approach_factor: float = 1.0
    # The factor for a swing whose sole passes over a terrain edge or changes height (None: swing_approach_factor):
    # a slower approach leaves less of the swing's time to its top section, where the towed foot, lagging the
    # faster tractor, cuts the corners over the edge
    swing_approach_factor_over_edges: float | None = None
    swing_tow_clearance: bool = False  # raise the swing path until the predicted towed foot clears terrain edges
    # [s] the law's horizon ends this long before the swing's T: the touchdown that ends the step comes about
    # this early (touchdown_depth), and the capture point, moving fast at landing, must be on target by then
    touchdown_lead: float = 0.0
    touchdown_lead_predicted: bool = False  # instead: from the towed foot predicted at lift-off, step by step
    # and corrected by the median timing error (touchdown against that prediction) of the last this many level
    # swings, from the first: the tow model's bias, learnt. A step whose landing moved or whose time was shortened
    # while the law's horizon was open (a push), or whose touchdown came further from the prediction than the
    # predicted lead (so with no lead nothing is learnt), teaches nothing; a median keeps one odd step from
    # re-timing the next. A swing over a terrain edge or a height change neither learns nor is corrected (0: off)
    touchdown_lead_window: int = 0
    first_step_extra: float = 0.0  # [s] added to T of the first step (from standing the CP must first reach the pivot)
    cp_offset: bool = False  # aim the law at the periodic-gait capture point toward the next step, not the landing
    transfer_time: float = 0.0  # [s] the law's aim is drawn toward the pivot: its target is reached this long after touchdown


@dataclass(frozen=True)
class WbcParams:
    """Task weights (placo soft tasks) and filter times [s]."""

    com_weight: float = 10.0
    swing_position_weight: float = 10.0
    swing_orientation_weight: float = 1.0
    trunk_weight: float = 1.0
    posture_weight: float = 1e-3
    zmp_compensation_time: float = 0.01  # [s] 0: no multibody ZMP compensation
    zmp_compensation_hold: float = 0.03  # [s] eps is held this long after a touchdown (at 0 with the reset)
    zmp_compensation_max: float = 0.1  # [m] bound of each component of eps
    zmp_compensation_reset: bool = True  # eps restarts from 0 at a touchdown or lift-off
    acceleration_filter_time: float = 0.005  # [s] low-pass of the finite-difference ddq
    com_height_time: float = 0.2  # [s] time constant of the reference COM height following the support ground
    com_height_max_acceleration: float = math.inf  # [m/s^2] bound of the reference COM's vertical acceleration
    # Step down: while the current step lands below the support ground, the COM height follows the landing's
    # ground instead, so the robot lowers itself on the stance leg during the swing and the landing leg does
    # not arrive stretched (off: the COM stays up to the touchdown and the lower leg must reach down).
    com_height_lead_down: bool = False
    # Step up: while the swing foot is still below the stance sole, the COM height's ground is lowered by this
    # fraction of the gap (0: off, the COM rises over the stance sole at lift-off; 1: it follows the swing
    # foot), so the trailing leg, still on the lower tread, is not stretched straight (singular IK).
    com_height_lead_up: float = 0.0
    # A weak pull of the open-loop reference COM toward the measured one (0: off), so that the stance-ankle PD
    # stops spending centre of pressure on the reference's drift:
    com_pull_position: float = 5.0  # [1/s] rate at which the reference COM is pulled toward the measured one
    com_pull_velocity: float = 5.0  # [1/s] same for its velocity
    # The reference COM's acceleration is the COM-ZMP model's (eq. 1) at the MEASURED COM, zeta^2 (x - u), not at
    # the reference's own: after a push the reference, an unstable pendulum of its own, does not diverge away from
    # the robot (the pulls above then only close a stable error loop).
    com_reference_measured: bool = False
    # [m] the desired ZMP that drives the reference is drawn back to at most this far outside the support region
    # in force: a saturated law's demand far off the soles (a push) otherwise accelerates the reference as no
    # contact can (inf: off)
    zmp_reference_max_outside: float = math.inf
    # The swing foot's IK target is kept within the leg's straight length (its first joint to the foot frame, from
    # the model) less this [m] (inf: off): a target beyond it stretched the swing leg, its ankle roll at the limit,
    # until the IK's step diverged.
    swing_reach_margin: float = math.inf
    # The IK's joint limits as a velocity damper (0: off, placo's own bound q + dq within the limits): within
    # `joint_limit_damping_distance` [rad] of a limit a joint closes at most dt / this time [s] of its gap a tick,
    # so it comes to rest on the limit over ~this time. Stopped in one tick, the other joints' speeds jumped (the
    # G1's swing ankle pitch reaching its limit on stair descents: 140 rad/s^2 at the hip, the multibody ZMP 0.2 m off).
    joint_limit_damping_time: float = 0.0
    joint_limit_damping_distance: float = 0.1  # [rad]
    fixed_joints: str = ""  # regex (re.search) of joints the IK leaves at the standing pose (arms, head)
    # Stance-ankle compliance: the PD gains of the ankles of the feet on the ground are scaled by this, so that
    # their torque, hence the centre of pressure under the sole, is mostly the feed-forward's (1: off).
    stance_ankle_gain: float = 0.3
    ankle_joints: str = ""  # regex with "{side}" (left / right) matching a foot's ankle joints
    # The stabilizer (controller.stabilizer), off at 0. COP feedback: each foot on the ground gets the ankle
    # torque gain x F_z x (desired - measured COP) on top of its PD and feed-forward, the desired COP being the
    # desired ZMP on the stance sole in single support and its split between the soles in double support, the
    # soles shrunk by `cop_feedback_margin`. Above ~0.6 the loop, one tick late, oscillates.
    cop_feedback_gain: float = 0.0  # [-]
    cop_feedback_margin: float = 0.01  # [m]
    # Foot force difference control in double support: the feet's targets move apart vertically at this rate per
    # newton of error in (f_left - f_right), leaking away with `force_difference_leak_time`.
    force_difference_gain: float = 0.0  # [m/(N s)]
    force_difference_leak_time: float = 0.1  # [s]
    # Measured-ZMP compensation, off at 0: eps low-passes (w * measured COP + (1 - w) * the reference's
    # inverse-dynamics COP) - the model's input, so the reference shifts until the MEASURED COP is on the desired.
    zmp_compensation_measured: float = 0.0  # w
    # [s] > 0: the rest of the measured COP enters too, through a complementary filter: a low-pass with this time
    # constant of (1 - w) * (measured COP - the reference's COP) is added to the target, so that what the model
    # misses (a push, a late or weak actuator) is carried in full, but that share without the sensor's delay and
    # noise at the fast zmp_compensation_time (0: off, the blend above alone)
    zmp_compensation_bias_time: float = 0.0
    # Touchdown: the landed foot's IK target starts where the IK had the foot (levelled) and moves to its measured
    # pose with this time constant (0: at once). At once, the IK's solution jumps on the touchdown tick: the joint
    # targets, and through the differenced dq and ddq the feed-forward torques, jump with it (the G1's legs hit
    # their torque limits so).
    anchor_time: float = 0.1  # [s]
    # Lift-off: the swing foot's task turns from hard to soft and the IK's solution jumps (a few mrad); with this
    # set, dq is kept on that tick instead of differenced through the jump (a ddq spike of ~100 rad/s^2 otherwise).
    lift_off_keep_velocity: bool = True

    def __post_init__(self):
        if not self.swing_reach_margin >= 0.0:  # also NaN
            raise ValueError(f"WbcParams.swing_reach_margin must be >= 0 m, inf for off "
                             f"(got {self.swing_reach_margin!r})")
        if not (math.isfinite(self.joint_limit_damping_time) and self.joint_limit_damping_time >= 0.0):
            raise ValueError(f"WbcParams.joint_limit_damping_time must be finite and >= 0 s, 0 for off "
                             f"(got {self.joint_limit_damping_time!r})")
        if not (math.isfinite(self.joint_limit_damping_distance) and self.joint_limit_damping_distance > 0.0):
            raise ValueError(f"WbcParams.joint_limit_damping_distance must be finite and > 0 rad "
                             f"(got {self.joint_limit_damping_distance!r})")
        if not self.zmp_reference_max_outside >= 0.0:  # also NaN
            raise ValueError(f"WbcParams.zmp_reference_max_outside must be >= 0 m, inf for off "
                             f"(got {self.zmp_reference_max_outside!r})")
        for name in ("cop_feedback_gain", "cop_feedback_margin", "force_difference_gain"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"WbcParams.{name} must be finite and >= 0 (got {value!r})")
        if not (math.isfinite(self.force_difference_leak_time) and self.force_difference_leak_time > 0.0):
            raise ValueError(f"WbcParams.force_difference_leak_time must be finite and > 0 s "
                             f"(got {self.force_difference_leak_time!r})")
        for name in ("zmp_compensation_bias_time", "anchor_time"):  # [s] time constants, 0 for off
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"WbcParams.{name} must be finite and >= 0 s (got {value!r})")
