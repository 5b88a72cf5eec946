"""proact.perception: keypoint sources, the keypoint filter and object detections.

- `sources`: `RawFrame`, `SimulatedSensor` / `SensorConfig`, `RecordedSource`, OpenPose JSON.
- `filter`: `KeypointFilter` / `FilterConfig`: raw frames of one person -> the
  `proact.human.HumanEstimate` (its contract: `proact.human.estimate`).
- `bodyprior`: anthropometric reach of the skeleton: body-model balls, plausibility gate.
- `multi`: `PeopleTracker` / `TrackerConfig`: several skeletons per frame, one filter per person.
- `held`: `HeldBlockTracker` (a block seen leaving the table is held until inserted).
- `objects`: `ObjectDetector` (blocks, container) and `InsertionDetector` (block-inserted events).
"""

from proact.perception.filter import FilterConfig, FilterStats, KeypointFilter
from proact.perception.held import HeldBlockTracker
from proact.perception.multi import PeopleTracker, TrackerConfig
from proact.perception.objects import (
    Detection,
    DetectorConfig,
    InsertionConfig,
    InsertionDetection,
    InsertionDetector,
    ObjectDetector,
)
from proact.perception.sources import (
    CameraIntrinsics,
    KeypointSource,
    RawFrame,
    RecordedSource,
    SensorConfig,
    SimulatedSensor,
    SimulatedSource,
    SourceContractError,
    check_keypoint_source,
    depth_at_pixels,
    read_openpose_json,
    read_openpose_sequence,
)

__all__ = [
    "CameraIntrinsics",
    "Detection",
    "DetectorConfig",
    "FilterConfig",
    "FilterStats",
    "HeldBlockTracker",
    "InsertionConfig",
    "InsertionDetection",
    "InsertionDetector",
    "KeypointFilter",
    "KeypointSource",
    "ObjectDetector",
    "PeopleTracker",
    "RawFrame",
    "RecordedSource",
    "SensorConfig",
    "SimulatedSensor",
    "SimulatedSource",
    "SourceContractError",
    "TrackerConfig",
    "check_keypoint_source",
    "depth_at_pixels",
    "read_openpose_json",
    "read_openpose_sequence",
]
