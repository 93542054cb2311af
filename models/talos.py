"""PAL Robotics TALOS (example-robot-data `talos_reduced_box.urdf`: 32 actuated joints, 90.3 kg, 1.67 m, box
feet 0.21 x 0.13 m). Sources and measurements behind these values: models/README.md."""

from controller.footsteps import StepLimits
from controller.types import WbcParams
from models.profile import GaitSettings, JointGroup, RobotProfile

# Half-sitting posture (knees bent ~0.86 rad), arms slightly abducted.
_LEG = {"1": 0.0, "2": 0.0, "3": -0.411354, "4": 0.859395, "5": -0.448041, "6": -0.001708}
_POSTURE = {
    **{f"leg_{s}_{i}_joint": v for s in ("left", "right") for i, v in _LEG.items()},
    "torso_2_joint": 0.006761,
    "arm_left_1_joint": 0.25847, "arm_left_2_joint": 0.173046, "arm_left_4_joint": -0.525366,
    "arm_right_1_joint": -0.25847, "arm_right_2_joint": -0.173046, "arm_right_4_joint": -0.525366,
    "arm_left_7_joint": 0.1, "arm_right_7_joint": 0.1,
}  # fmt: skip

PROFILE = RobotProfile(
    name="talos",
    # max_drop: 0.13 m down falls on 0.25 m treads, 0.16 m on 0.25 and 0.35 m (0.16 m up completes on all three).
    steps=StepLimits(nominal_length=0.25, max_length=0.32, max_rise=0.16, max_drop=0.12, edge_margin=0.02,
                     riser_margin=0.02, max_yaw=0.4, max_yaw_in_place=1.2),
    # transfer_time 0.02 s (as the G1's): the law's aim allows for the load transfer after touchdown, which catches
    # more pushes; max_swing_speed: without it a lift-off late in a fast step left 0.3 s to swing 0.6-0.7 m.
    # touchdown_depth 2 mm: deeper, the stiff leg presses the landing foot into the ground and the load bounces
    # between the feet; at 0 mm the touchdown comes late (models/README.md).
    # shift_plan_with_landing: after a catch step the next steps keep their stride and stance width instead of
    # stepping back across the push (backward 40 N s held at 3 of 4 onsets, 1 before).
    # saturated_lift_off 10 ms: a catch step that lands short of its point (a push too large for one step) is
    # followed at once by the stance foot's own step (backward 67.5 N s held at 3 of 4 onsets, 0 before).
    # swing_approach_factor 25: the last 3 cm of a level swing crossed 25x slower, the foot lands at 0.1-0.2 m/s; at
    # 3x a fast step's touchdown (0.5 m/s, 2.4 kN) lifted the robot off its stance foot. Over an edge 3x: at 25x the
    # towed foot, hurried over the top, struck the edges (24 of 94 random walkways fell) (models/README.md).
    # lift_off_unloaded_time 10 ms: a one-tick dip of the leaving foot's force (the other foot's touchdown
    # settling) let it lift still carrying ~600 N on turning steps. touchdown_lead_window 5: the touchdowns came
    # 2-10 ms before the predicted tow's (the tow's f_VT acts on the measured foot, which lags its reference);
    # the median of the last 5 unpushed level steps' errors is learnt from the first (models/README.md).
    gait=GaitSettings(reach=0.45, swing_clearance=0.04, landing_by_contact=True, touchdown_depth=0.002,
                      min_swing_duration=0.3, lift_off_wait=0.1, lift_off_unloaded_time=0.01,
                      touchdown_lead_window=5, com_filter_rate=50.0, cp_offset=True,
                      touchdown_lead_predicted=True,
                      swing_approach_height=0.03, swing_approach_factor=25.0, swing_approach_factor_over_edges=3.0,
                      modify_landing=True, modify_landing_deadband=0.01, modify_landing_min_time=0.1, modify_landing_rate=5.0,
                      modify_landing_tread_margin=0.02, shorten_steps=True, swing_tow_clearance=True,
                      shift_plan_with_landing=True, max_swing_speed=1.2, transfer_time=0.02,
                      saturated_lift_off=0.01),
    urdf="talos_data/robots/talos_reduced_box.urdf",
    base_link="base_link",
    ankle_links=("leg_left_6_link", "leg_right_6_link"),
    shin_links=("leg_left_4_link", "leg_right_4_link"),
    trunk_link="torso_2_link",
    sole_size=(0.21, 0.13),  # the URDF's foot box <box size="0.21 0.13 0.02"/> at z -0.1
    sole_depth=0.11,
    sole_offset_x=0.0,
    sole_thickness=0.02,
    foot_box=(-0.116, 0.105, 0.065, -0.02),  # ankle mesh extent
    shin_radius=0.06,
    com_height=0.87,
    stance_width=0.17,
    posture=_POSTURE,
    joint_groups=(
        JointGroup(r"^(leg|torso)_", natural_frequency=316.2, damping_ratio=3.162, armature=0.1),
        JointGroup(r"^arm_", natural_frequency=141.4, damping_ratio=1.414, armature=0.05),
        JointGroup(r"^head_", natural_frequency=100.0, damping_ratio=1.0, armature=0.01),
        JointGroup(r"^gripper_", natural_frequency=44.72, damping_ratio=0.4472, armature=0.01),
    ),
    # zmp_compensation_time 4 ms: the swing foot's forward acceleration swings by ~20 m/s^2 in ~30 ms in mid-swing on
    # fast steps, and a 10 ms filter followed the COP it moves late. Its target is half the measured COP, half the
    # reference's own; the other half of the measured COP comes in through a 10 ms bias, so that a push is borne
    # in full but the fast filter passes on only half the sensor's delay (models/README.md).
    # The stabilizer (controller.stabilizer): COP feedback at half the error, foot force difference control at
    # 5e-5 m/(N s): at 1e-4 the loads of a long double support (feet together at the end of a turning walk)
    # swung between the feet and the robot did not come to rest; at 2e-4 talos_flat's double supports did
    # (models/README.md). The compensation's eps restarts at each contact switch and waits out 30 ms after a
    # touchdown (the defaults): kept through the short double supports of T 0.6 s walks, it ran into its bound.
    wbc=WbcParams(fixed_joints=r"^(arm|gripper|head)_", ankle_joints=r"^leg_{side}_[56]_joint",
                  com_height_lead_down=True,
                  com_height_lead_up=1.0, com_height_max_acceleration=2.0, zmp_compensation_measured=0.5,
                  zmp_compensation_time=0.004, zmp_compensation_bias_time=0.010,
                  cop_feedback_gain=0.5, force_difference_gain=5e-5),
)
