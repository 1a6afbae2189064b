"""What calls answer, as plain dataclasses made from the contract's messages (each keeps the
message it came from in `raw`, left out of its repr)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional, Tuple

Roi = Tuple[int, int, int, int]


def _roi(rect: Any) -> Roi:
    return (rect.x, rect.y, rect.width, rect.height)


@dataclass(frozen=True)
class Point3D:
    """Metres; in the left camera's optical frame (x right, y down, z forward) unless the
    field holding it says base."""

    x: float
    y: float
    z: float


Covariance = Tuple[Tuple[float, float, float], Tuple[float, float, float], Tuple[float, float, float]]


def _covariance(values: Any) -> Optional[Covariance]:
    """A 3x3 covariance (m²) from the contract's row-major list; None when absent."""
    if len(values) != 9:
        return None
    return tuple(tuple(values[row * 3 : row * 3 + 3]) for row in range(3))  # type: ignore[return-value]


@dataclass(frozen=True)
class FeaturePoint:
    name: str
    u: float
    v: float


@dataclass
class Camera:
    id: str
    driver: str
    description: str
    width: int
    height: int
    stereo: bool
    state: str
    raw: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def of(cls, info: Any) -> "Camera":
        from .v1 import camera_pb2

        return cls(
            id=info.id,
            driver=info.driver,
            description=info.description,
            width=info.width,
            height=info.height,
            stereo=len(info.eyes) == 2,
            state=camera_pb2.CameraState.Name(info.health.state)
            .removeprefix("CAMERA_STATE_")
            .lower(),
            raw=info,
        )


@dataclass
class RecognizedObject:
    class_name: str
    confidence: float
    bbox: Roi
    hue_interval: Tuple[int, int]
    uncertainty: Optional[float]
    feature_points: List[FeaturePoint]
    raw: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def of(cls, message: Any) -> "RecognizedObject":
        return cls(
            class_name=message.class_name,
            confidence=message.confidence,
            bbox=_roi(message.bbox),
            hue_interval=(message.hue_interval.lo, message.hue_interval.hi),
            uncertainty=message.uncertainty if message.HasField("uncertainty") else None,
            feature_points=[FeaturePoint(p.name, p.u, p.v) for p in message.feature_points],
            raw=message,
        )


@dataclass
class Segmentation:
    objects: List[RecognizedObject]
    roi: Roi
    frame_sequence: int
    raw: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def of(cls, response: Any) -> "Segmentation":
        return cls(
            objects=[RecognizedObject.of(o) for o in response.objects],
            roi=_roi(response.roi),
            frame_sequence=response.frame_sequence,
            raw=response,
        )

    def of_class(self, class_name: str) -> List[RecognizedObject]:
        return [o for o in self.objects if o.class_name == class_name]


@dataclass
class Object3D:
    class_name: str
    confidence: float
    position_m: Point3D
    depth_sigma_m: float
    height_m: Optional[float]
    width_m: Optional[float]
    points_m: dict
    # position_m's 3x3 covariance in the camera's frame (m²).
    covariance: Optional[Covariance] = None
    # The same point in the robot's base frame, with a covariance that holds the hand-eye
    # calibration's and the robot pose's uncertainty; None when the base frame is not known
    # (Reconstruction.base_frame_unavailable says why).
    base_position_m: Optional[Point3D] = None
    base_covariance: Optional[Covariance] = None
    # The World Model's scene object this view of it went into (Rovis.scene()); "" when the
    # scene was left alone (no base frame, an uploaded pair).
    scene_object_id: str = ""
    raw: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def of(cls, message: Any) -> "Object3D":
        def point(p: Any) -> Point3D:
            return Point3D(p.x, p.y, p.z)

        base = message.base_position_m if message.HasField("base_position_m") else None
        return cls(
            class_name=message.class_name,
            confidence=message.confidence,
            position_m=point(message.position_m),
            depth_sigma_m=message.depth_sigma_m,
            height_m=message.height_m or None,
            width_m=message.width_m or None,
            points_m={p.name: point(p.position_m) for p in message.feature_points},
            covariance=_covariance(message.covariance),
            base_position_m=point(base) if base is not None else None,
            base_covariance=_covariance(message.base_covariance),
            scene_object_id=message.scene_object_id,
            raw=message,
        )


@dataclass
class Reconstruction:
    """Reconstruct's whole answer: the objects, the frame their positions are in, and
    base_T_camera (x, y, z, qw, qx, qy, qz) when the camera's mount placed them in the base
    frame, or why not."""

    objects: List[Object3D]
    camera_frame: str
    base_t_camera: Optional[Tuple[float, float, float, float, float, float, float]]
    base_frame_unavailable: str
    raw: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def of(cls, message: Any) -> "Reconstruction":
        base = None
        if message.HasField("base_t_camera"):
            t, q = message.base_t_camera.transform.translation, message.base_t_camera.transform.rotation
            base = (t.x, t.y, t.z, q.w, q.x, q.y, q.z)
        return cls(
            objects=[Object3D.of(o) for o in message.objects],
            camera_frame=message.camera_frame,
            base_t_camera=base,
            base_frame_unavailable=message.base_frame_unavailable,
            raw=message,
        )


@dataclass
class InspectionStep:
    """One step's verdict: its measured value, and its `margin`, how far inside the limits
    that decided it (0 at a limit, negative outside; None where no limit decided)."""

    name: str
    kind: str
    passed: bool
    value: Optional[float]
    reason: str
    decides: bool
    margin: Optional[float] = None


@dataclass(frozen=True)
class TaskVersion:
    """One stored version of an inspection task, with where its task stands: `active_version`
    is what inspections of version 0 run, `latest_version` its newest (a draft while it is not
    the active one)."""

    name: str
    version: int
    active_version: int
    latest_version: int
    steps: List[str]
    raw: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def of(cls, info: Any) -> "TaskVersion":
        return cls(
            name=info.name,
            version=info.version,
            active_version=info.active_version,
            latest_version=info.latest_version,
            steps=[step.name for step in info.steps],
            raw=info,
        )

    @property
    def is_draft(self) -> bool:
        return self.version != self.active_version


@dataclass
class InspectionResult:
    task: str
    version: int
    passed: bool
    steps: List[InspectionStep]
    source: str
    result_id: int
    trigger_label: str
    millis: float
    # A trial (overrides, an upload, a version that is not active) is answered only: not
    # kept, published or counted as the line's verdict; trial_reason says why.
    trial: bool = False
    trial_reason: str = ""
    raw: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def of(cls, response: Any) -> "InspectionResult":
        return cls(
            task=response.task,
            version=response.version,
            passed=response.passed,
            steps=[
                InspectionStep(
                    name=s.name,
                    kind=s.kind,
                    passed=s.passed,
                    value=s.value if s.HasField("value") else None,
                    reason=s.reason,
                    decides=s.decides,
                    margin=s.margin if s.HasField("margin") else None,
                )
                for s in response.steps
            ],
            source=response.source,
            result_id=response.result_id,
            trigger_label=response.trigger_label,
            millis=response.millis,
            trial=response.trial,
            trial_reason=response.trial_reason,
            raw=response,
        )

    @property
    def failed_steps(self) -> List[InspectionStep]:
        return [s for s in self.steps if s.decides and not s.passed]


@dataclass
class TrackedFrame:
    frame_sequence: int
    objects: List[Tuple[int, RecognizedObject]]
    full_sweep: bool
    # The objects are followed as candle light needs (the ROI's 5x5 mean at the lower floor).
    dim_light: bool = False
    raw: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def of(cls, response: Any) -> "TrackedFrame":
        return cls(
            frame_sequence=response.frame_sequence,
            objects=[(t.id, RecognizedObject.of(t.object)) for t in response.objects],
            full_sweep=response.full_sweep,
            dim_light=response.dim_light,
            raw=response,
        )


@dataclass
class SceneObject:
    """One object of the World Model's scene, in the robot's base frame: its reference point
    (a bottle's top neck, a handle's middle) fused over every view that found it, with its 3x3
    covariance (m²), and its collision primitive in MoveIt's conventions (`kind` "cylinder"
    with `dimensions` (height, radius), or "box" with (x, y, z); `pose` base_T_primitive as
    (x, y, z, qw, qx, qy, qz) at the shape's centre)."""

    id: str
    class_name: str
    position_m: Point3D
    covariance: Optional[Covariance]
    kind: str
    dimensions: Tuple[float, ...]
    pose: Tuple[float, float, float, float, float, float, float]
    observations: int
    stale: bool
    source_camera: str
    last_seen: float
    raw: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def of(cls, message: Any) -> "SceneObject":
        primitive = message.primitive
        t, q = primitive.pose.translation, primitive.pose.rotation
        kinds = {1: "cylinder", 2: "box"}
        return cls(
            id=message.id,
            class_name=message.class_name,
            position_m=Point3D(message.position_m.x, message.position_m.y, message.position_m.z),
            covariance=_covariance(message.covariance),
            kind=kinds.get(primitive.kind, "unknown"),
            dimensions=tuple(primitive.dimensions),
            pose=(t.x, t.y, t.z, q.w, q.x, q.y, q.z),
            observations=message.observations,
            stale=message.stale,
            source_camera=message.source_camera,
            last_seen=message.last_seen.seconds + message.last_seen.nanos / 1e9,
            raw=message,
        )


@dataclass
class AuditRecord:
    """One change in the server's audit trail: who made it and why, what it changed, the
    sha256 of the content before and after (empty where there was none)."""

    id: int
    time: float
    who: str
    operation: str
    subject: str
    before_sha256: str
    after_sha256: str
    reason: str

    @classmethod
    def of(cls, record: Any) -> "AuditRecord":
        return cls(
            id=record.id,
            time=record.time.seconds + record.time.nanos / 1e9,
            who=record.who,
            operation=record.operation,
            subject=record.subject,
            before_sha256=record.before_sha256,
            after_sha256=record.after_sha256,
            reason=record.reason,
        )


@dataclass
class StepDifference:
    """One field of one step that a replay computed otherwise (step "" is the verdict)."""

    step: str
    field: str
    archived: str
    replayed: str


@dataclass
class Replay:
    """An archived result run again: whether every step came out the same, and if not, what
    differs; the replay itself (a trial) and what changed in the server's build or settings."""

    result_id: int
    identical: bool
    differences: List[StepDifference]
    archived: InspectionResult
    replayed: InspectionResult
    environment_changes: List[str]

    @classmethod
    def of(cls, response: Any) -> "Replay":
        return cls(
            result_id=response.archived.result_id,
            identical=response.identical,
            differences=[
                StepDifference(d.step, d.field, d.archived, d.replayed) for d in response.differences
            ],
            archived=InspectionResult.of(response.archived.result),
            replayed=InspectionResult.of(response.replayed),
            environment_changes=list(response.environment_changes),
        )
