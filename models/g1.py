"""Unitree G1 (example-robot-data `g1_29dof_rev_1_0.urdf`: 29 actuated joints, 33.3 kg, ~1.23 m, sole
0.18 x 0.06 m from its four contact spheres). Sources and measurements behind these values: models/README.md."""

from controller.footsteps import StepLimits
from controller.types import WbcParams
from models.profile import GaitSettings, JointGroup, RobotProfile

_POSTURE = {
    **{f"{s}_{j}_joint": v for s in ("left", "right")
       for j, v in (("hip_pitch", -0.36), ("knee", 0.78), ("ankle_pitch", -0.41))},
    "left_shoulder_roll_joint": 0.2, "right_shoulder_roll_joint": -0.2,
    "left_elbow_joint": 0.6, "right_elbow_joint": 0.6,
}  # fmt: skip

PROFILE = RobotProfile(
    name="g1",
    # max_drop 0.10 m: walked on 0.25-0.35 m treads with no edge contact once the COM's drop was bounded
    # (`com_height_max_acceleration`; 3-33 toe / heel box contacts a walk before, with max_drop 0.08 m).
    steps=StepLimits(nominal_length=0.15, max_length=0.25, max_rise=0.10, max_drop=0.10, edge_margin=0.03,
                     riser_margin=0.035, max_yaw=0.3, max_yaw_in_place=1.2, max_backward=0.08,
                     max_lateral=0.06),
    # touchdown_depth 2 mm: deeper, the stiff leg presses the landing foot into the ground and the load bounces
    # between the feet (models/README.md).
    # swing_tow_clearance: at 0.08 m up on 0.35 m treads the towed toe box struck the riser and the G1 fell.
    # From standing the desired ZMP enters the 6 cm wide pivot sole only ~0.52 s into the first step whatever T
    # is, so the first step gets 0.5 s more for a usable swing.
    # swing_approach_factor 25 on level swings, 3 over edges: as TALOS. lift_off_wait 0.1 s: without it a fast step
    # lifted the leaving foot on the touchdown tick, still loaded; lift_off_unloaded_time 10 ms: the leaving foot's
    # force dips under the threshold for a tick or two as the other foot's touchdown settles, then carries 80-160
    # N again. touchdown_lead_window 5: the touchdowns came 5-20 ms before the law's horizon ended, the capture
    # point short of its target (both as TALOS; models/README.md).
    gait=GaitSettings(reach=0.35, swing_clearance=0.05, landing_by_contact=True, touchdown_depth=0.002,
                      min_swing_duration=0.3, lift_off_wait=0.1, lift_off_unloaded_time=0.01,
                      touchdown_lead_window=5, com_filter_rate=50.0, first_step_extra=0.5,
                      cp_offset=True, swing_approach_height=0.03, swing_approach_factor=25.0,
                      swing_approach_factor_over_edges=3.0, touchdown_lead=0.01, touchdown_lead_predicted=True,
                      modify_landing=True, modify_landing_deadband=0.01, modify_landing_min_time=0.2,
                      modify_landing_rate=2.0, modify_landing_tread_margin=0.03, shorten_steps=True,
                      zmp_margin=0.012, transfer_time=0.03, saturated_lift_off=0.01,
                      shift_plan_with_landing=True, swing_tow_clearance=True),
    urdf="g1_description/urdf/g1_29dof_rev_1_0.urdf",
    base_link="pelvis",
    ankle_links=("left_ankle_roll_link", "right_ankle_roll_link"),
    shin_links=("left_knee_link", "right_knee_link"),
    trunk_link="torso_link",
    # The URDF's 4 contact spheres (r 5 mm) at x {-0.05, 0.12}, y +-0.025 / +-0.03, z -0.03:
    sole_size=(0.18, 0.06),
    sole_depth=0.035,
    sole_offset_x=0.035,
    sole_thickness=0.01,
    foot_box=(-0.066, 0.142, 0.038, 0.02),  # ankle roll link mesh extent
    shin_radius=0.035,
    com_height=0.66,
    stance_width=0.237,
    posture=_POSTURE,
    # wn is set so that armature wn^2 is the stiffness the G1's walks were tuned with (2500 N m/rad on the legs
    # and waist, 50 on the wrists, 300 on the shoulders and elbows) and zeta = wn x 0.01 s (kv = kp / 50):
    # its stair walks do not survive a 1e-4 change of these gains (models/README.md, measured).
    joint_groups=(
        JointGroup(r"_(hip|knee)_", natural_frequency=(2500 / 0.02) ** 0.5, damping_ratio=(2500 / 0.02) ** 0.5 / 100, armature=0.02),
        JointGroup(r"_ankle_", natural_frequency=(2500 / 0.007) ** 0.5, damping_ratio=(2500 / 0.007) ** 0.5 / 100, armature=0.007),
        JointGroup(r"^waist_", natural_frequency=(2500 / 0.01) ** 0.5, damping_ratio=(2500 / 0.01) ** 0.5 / 100, armature=0.01),
        JointGroup(r"_wrist_", natural_frequency=(50 / 0.004) ** 0.5, damping_ratio=(50 / 0.004) ** 0.5 / 100, armature=0.004),
        JointGroup(r"_(shoulder|elbow)_", natural_frequency=(300 / 0.004) ** 0.5, damping_ratio=(300 / 0.004) ** 0.5 / 100, armature=0.004),
    ),
    # com_height_lead_up 1: on a step up the COM rises only as the trailing foot does; rising at lift-off it
    # straightened the trailing knee to its limit within 0.25 s (IK jumps, every leg joint saturated).
    # zmp_compensation_time 5 ms follows the swing leg's share of the ZMP (3 ms swayed with 3 ticks of latency).
    # com_height_lead_down: 0.08 m down, the landing leg arrived stretched (IK singular) and the G1 fell.
    # The stabilizer (controller.stabilizer): COP feedback at half the error, foot force difference control at
    # 1e-4 m/(N s) (models/README.md).
    # com_reference_measured, zmp_reference_max_outside 2 cm: after a push the reference COM neither runs off on
    # its own pendulum nor follows a saturated demand off the soles (with saturated_lift_off: 50 of 64 push cells
    # against 43).
    # swing_reach_margin 15 mm: after a two-step catch the next swing leg, stretched toward a target near the ground
    # 0.3 m from the other foot, its ankle roll at the limit, made the IK's step diverge (joint speeds to 5000 rad/s)
    # and the G1 fell; 5 mm still did (models/README.md).
    # zmp_compensation_hold 60 ms (TALOS 30): eps waits out a touchdown's transient; 15 / 30 / 60 / 100 ms: random
    # family walks over 20 mm SS 20 / 6 / 4 / 5 of 100, against 14 held after lift-offs too (models/README.md).
    # joint_limit_damping_time 30 ms: on stair descents the swing ankle's pitch reached its -0.873 rad limit at
    # ~0.6 rad/s and stopped within a tick; the hip roll's speed jumped 1.3 rad/s and the multibody ZMP 0.2 m
    # (20 / 60 ms: less gained on the stair grid, models/README.md).
    # com_height_max_acceleration 2 m/s^2 (TALOS's): unbounded, the COM's drop toward a lower landing started at
    # 0.3 m/s within a tick of the touchdown before it, and the G1 left the ground for ~25 ms (both feet unloaded).
    wbc=WbcParams(fixed_joints=r"_(shoulder|elbow|wrist)_", ankle_joints=r"^{side}_ankle_",
                  zmp_compensation_measured=1.0, zmp_compensation_time=0.005, zmp_compensation_hold=0.06,
                  com_height_lead_up=1.0, com_height_lead_down=True, com_height_max_acceleration=2.0,
                  com_reference_measured=True,
                  zmp_reference_max_outside=0.02, swing_reach_margin=0.015, joint_limit_damping_time=0.03,
                  cop_feedback_gain=0.5, force_difference_gain=1e-4),
)
