"""Python client of rovisd, the ROVIS robot-vision server.

    from rovis import Rovis
    with Rovis("127.0.0.1:50051") as vision:
        roi = vision.roi_from_click("bumblebee", click=(405, 260))
        for obj in vision.reconstruct("bumblebee", roi=roi):
            print(obj.class_name, obj.position_m, obj.depth_sigma_m)

Results are plain dataclasses (their repr shows classes and values); every refusal is a
RovisError carrying the gRPC code and the offending fields. The message and gRPC modules
(rovis.v1) are generated from the server's contract when the package is built.
"""

from .client import Bayer, Rovis
from .errors import FieldViolation, RovisError
from .results import (
    AuditRecord,
    Camera,
    FeaturePoint,
    InspectionResult,
    InspectionStep,
    Object3D,
    Point3D,
    RecognizedObject,
    Reconstruction,
    Replay,
    SceneObject,
    Segmentation,
    StepDifference,
    TaskVersion,
    TrackedFrame,
)

__all__ = [
    "AuditRecord",
    "Bayer",
    "Camera",
    "FeaturePoint",
    "FieldViolation",
    "InspectionResult",
    "InspectionStep",
    "Object3D",
    "Reconstruction",
    "Point3D",
    "RecognizedObject",
    "Replay",
    "SceneObject",
    "StepDifference",
    "Rovis",
    "RovisError",
    "Segmentation",
    "TaskVersion",
    "TrackedFrame",
]
