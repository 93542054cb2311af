"""The paper's COM-ZMP point mass (sec. IV): a walker with kinematic feet, its soles given by the scenario."""

from controller.footsteps import StepLimits
from models.profile import GaitSettings, Profile

PROFILE = Profile(
    name="point-mass",
    steps=StepLimits(nominal_length=0.15, max_length=0.15, max_rise=0.05, edge_margin=0.005,
                     lateral_gap=0.005),
    gait=GaitSettings(reach=1.0, swing_clearance=0.02),
)
