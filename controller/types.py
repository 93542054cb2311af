"""The data that crosses the controller / plant interface, once per tick (plain numpy).

One controller, many plants: a plant (the point-mass COM-ZMP model, the MuJoCo humanoid) fills an `Estimate`
each tick; the controller answers with a `Command`. World frame, SI units throughout.
"""

from __future__ import annotations

import math

from dataclasses import dataclass, field

import numpy as np

from controller.support import Side, SoleShape, SupportRegion


@dataclass(frozen=True)
class Footstep:
    """A planned landing: which foot, and where its nominal point lands (world) [m]."""

    side: Side
    p_world: np.ndarray  # (3,)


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


@dataclass
class Command:
    """What the controller asks of the plant for one tick."""

    zmp: np.ndarray  # (3,) desired ZMP [m]; z = height of the ZMP plane (pivot sole)
    com_acc: np.ndarray  # (3,) desired COM acceleration [m/s^2] (eqs. 1-2; z: 0)
    zeta: float  # [1/s]
    phase: str  # "double_support" | "single_support" | "settle"
    support: SupportRegion  # the support region in force
    swing_side: Side | None = None
    swing_p_ref: np.ndarray | None = None  # (3,) [m] swing-foot reference at the end of the tick
    swing_v_ref: np.ndarray | None = None  # (3,) [m/s]
    swing_a_ref: np.ndarray | None = None  # (3,) [m/s^2]
    tractor_point: np.ndarray | None = None  # (3,) [m]
    landing_target: np.ndarray | None = None  # (3,) [m] current step's desired landing point
    remaining_time: float = 0.0  # [s] T


@dataclass
class Event:
    """A step event, for the recording and the summary."""

    tick: int
    kind: str  # "lift_off" | "landing" | "extension" | "extension_failed" | "rest" ...
    text: str
    data: dict = field(default_factory=dict)


@dataclass
class Landing:
    foot: Side
    tick: int
    step_duration: float  # [s] T actually used, after any extension
    planned: np.ndarray  # (3,) [m]
    actual: np.ndarray  # (3,) [m]
    cp: np.ndarray  # (2,) [m] capture point at the landing instant

    @property
    def error(self) -> float:
        return float(np.linalg.norm(self.actual[:2] - self.planned[:2]))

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
    settle_rate: float = 3.0  # [1/s] capture-point convergence rate at rest
    landing_by_contact: bool = False  # full body: touchdown (contact) ends the step, not the clock
    min_swing_duration: float = 0.2  # [s] a lift-off later than T - this delays the landing
    modify_landing: bool = True  # move the landing point when no extension keeps the ZMP inside (pushes)
    max_step_length: float = 1.0  # [m] reach from the pivot foot for a modified landing point
    # Guards of the landing-point modification (defaults: none, the point mass's exact plant needs none). A real
    # robot's desired ZMP grazes the sole edge by millimetres, and early in a step the law's sensitivity to the
    # landing point is ~e^(zeta T)/2: a 2 mm excursion would move the landing centimetres.
    modify_landing_deadband: float = 0.0  # [m] the desired ZMP must be this far outside the support to move it
    modify_landing_min_time: float = 0.0  # [s] no modification with less time than this left (too late to re-aim)
    modify_landing_rate: float = math.inf  # [m/s] the most the landing point moves per second
    modify_landing_tread_margin: float = 0.0  # [m] a modified sole stays this far inside its tread's edges
    touchdown_depth: float = 0.0  # [m] the swing path ends this far below the landing point: touch down early
    # [s] the law's horizon ends this long before the swing's T: the touchdown that ends the step comes about
    # this early (touchdown_depth), and the capture point, moving fast at landing, must be on target by then
    touchdown_lead: float = 0.0
    first_step_extra: float = 0.0  # [s] added to T of the first step (from standing the CP must first reach the pivot)
    cp_offset: bool = False  # aim the law at the periodic-gait capture point toward the next step, not the landing
    # Raise the swing path's top until the towed foot (predicted at lift-off, eq. 32 lags the tractor) clears
    # every terrain edge by swing_clearance with the sole's extent (controller.tractor.clear_swing_path).
    tow_clearance: bool = False
    tow_clearance_up: bool = False  # the same, only for steps landing higher than their takeoff (step ups)
