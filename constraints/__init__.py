"""Mid-level tier: demonstrations, key-frame learning, scenario models, envelopes, aggregation."""

from constraints.aggregator import (
    ConstraintAggregator,
    ConstraintGenerator,
    repair_envelope,
    standard_aggregator,
)
from constraints.alignment import ClusteredKeyframes, cluster_keyframes, dtw_path
from constraints.conditioning import ConditionedModel, condition_model, model_weights
from constraints.context import (
    ConstraintContext,
    HazardLike,
    OncomingLike,
    PerceivedObject,
    RoadLayout,
    relevant_hazards,
)
from constraints.curvature import LateralAccelerationGenerator, LateralAccelerationSettings
from constraints.ego_frame import (
    EgoFrameEnvelope,
    envelope_in_ego_frame,
    sub_lane_index,
    sub_lane_offset_m,
)
from constraints.emergency import EmergencyGenerator, EmergencySettings, PedestrianObservation
from constraints.envelope import Envelope, EnvelopeFlag
from constraints.following import (
    FollowingGenerator,
    FollowingSettings,
    idm_equilibrium_gap_m,
    idm_equilibrium_speed_mps,
)
from constraints.keyframes import KeyframeSettings, extract_keyframes
from constraints.learned_envelope import (
    LEARNED_HAZARDS,
    EnvelopeGenerator,
    GeneratorSettings,
    LearnedHazardGenerator,
    ModelChoice,
    body_reach_m,
)
from constraints.model import (
    MODEL_FILE_FORMAT,
    MODEL_FILE_VERSION,
    ScenarioModel,
    ScenarioModelSet,
    default_models,
)
from constraints.multi_hazard import HandOver, HandOverRule, hand_over
from constraints.obstacles import StaticObstacleGenerator, StaticObstacleSettings
from constraints.passing import PassingGenerator, PassingSettings, pass_gap
from constraints.plotting import plot_envelope_figure
from constraints.road_rules import OwnLaneAllowanceGenerator, RoadLimitsGenerator, SpeedLimitGenerator
from constraints.road_users import RoadUserTrack, road_user_from_object
from constraints.rule_based import (
    OcclusionSpeedLimitGenerator,
    OcclusionSpeedLimitSettings,
    stopping_speed_limit_mps,
)
from constraints.training import TrainingSettings, train_models, train_scenario_model
from constraints.yielding import YieldingGenerator, YieldingSettings

__all__ = [
    "LEARNED_HAZARDS",
    "MODEL_FILE_FORMAT",
    "MODEL_FILE_VERSION",
    "ClusteredKeyframes",
    "ConditionedModel",
    "ConstraintAggregator",
    "ConstraintContext",
    "ConstraintGenerator",
    "EgoFrameEnvelope",
    "EmergencyGenerator",
    "EmergencySettings",
    "Envelope",
    "EnvelopeFlag",
    "EnvelopeGenerator",
    "FollowingGenerator",
    "FollowingSettings",
    "GeneratorSettings",
    "HandOver",
    "HandOverRule",
    "HazardLike",
    "KeyframeSettings",
    "LateralAccelerationGenerator",
    "LateralAccelerationSettings",
    "LearnedHazardGenerator",
    "ModelChoice",
    "OcclusionSpeedLimitGenerator",
    "OcclusionSpeedLimitSettings",
    "OncomingLike",
    "OwnLaneAllowanceGenerator",
    "PassingGenerator",
    "PassingSettings",
    "PedestrianObservation",
    "PerceivedObject",
    "RoadLayout",
    "RoadLimitsGenerator",
    "RoadUserTrack",
    "ScenarioModel",
    "ScenarioModelSet",
    "SpeedLimitGenerator",
    "StaticObstacleGenerator",
    "StaticObstacleSettings",
    "TrainingSettings",
    "YieldingGenerator",
    "YieldingSettings",
    "body_reach_m",
    "cluster_keyframes",
    "condition_model",
    "default_models",
    "dtw_path",
    "envelope_in_ego_frame",
    "extract_keyframes",
    "hand_over",
    "idm_equilibrium_gap_m",
    "idm_equilibrium_speed_mps",
    "model_weights",
    "pass_gap",
    "plot_envelope_figure",
    "relevant_hazards",
    "repair_envelope",
    "road_user_from_object",
    "standard_aggregator",
    "stopping_speed_limit_mps",
    "sub_lane_index",
    "sub_lane_offset_m",
    "train_models",
    "train_scenario_model",
]
