"""The client: one gRPC channel to rovisd, typed calls, results as dataclasses."""

from __future__ import annotations

from pathlib import Path
from urllib.parse import quote
from typing import Iterator, List, Optional, Sequence, Tuple, Union

import grpc
import numpy as np

from .errors import RovisError
from .results import (
    AuditRecord,
    Camera,
    InspectionResult,
    Object3D,
    Reconstruction,
    Replay,
    Roi,
    SceneObject,
    Segmentation,
    TaskVersion,
    TrackedFrame,
)
from .v1 import (
    audit_pb2,
    audit_pb2_grpc,
    camera_pb2,
    camera_pb2_grpc,
    common_pb2,
    inspection_pb2,
    inspection_pb2_grpc,
    scene_pb2,
    scene_pb2_grpc,
    vision_pb2,
    vision_pb2_grpc,
)

_EYES = {"left": common_pb2.EYE_LEFT, "right": common_pb2.EYE_RIGHT}
# Room for a raw 14 MP frame, as the server allows by default.
_MAX_MESSAGE_BYTES = 64 * 1024 * 1024


def _rect(roi: Sequence[int], name: str = "roi") -> common_pb2.Rect:
    if len(roi) != 4:
        raise ValueError(f"{name} must be (x, y, width, height), got {roi!r}")
    x, y, width, height = (int(value) for value in roi)
    if min(x, y, width, height) < 0:
        raise ValueError(f"{name} must not be negative, got {roi!r}")
    return common_pb2.Rect(x=x, y=y, width=width, height=height)


class Bayer:
    """A colour sensor's raw 8-bit mosaic (rows x columns, one channel per pixel), to upload as
    the camera reads it out: a third of the bytes of BGR, demosaiced by the server. `pattern`
    is the 2x2 cell from the top-left pixel: "RGGB", "BGGR", "GRBG" or "GBRG".

        vision.segment(image=Bayer(raw, "RGGB"), roi=(345, 86, 309, 539))
    """

    _ENCODINGS = {
        "RGGB": common_pb2.IMAGE_ENCODING_RAW_BAYER_RGGB8,
        "BGGR": common_pb2.IMAGE_ENCODING_RAW_BAYER_BGGR8,
        "GRBG": common_pb2.IMAGE_ENCODING_RAW_BAYER_GRBG8,
        "GBRG": common_pb2.IMAGE_ENCODING_RAW_BAYER_GBRG8,
    }

    def __init__(self, mosaic: np.ndarray, pattern: str):
        if not isinstance(mosaic, np.ndarray) or mosaic.dtype != np.uint8 or mosaic.ndim != 2:
            raise ValueError("a Bayer mosaic must be a 2-D numpy uint8 array (rows x columns)")
        if pattern not in self._ENCODINGS:
            raise ValueError(f"pattern must be one of {sorted(self._ENCODINGS)}, got {pattern!r}")
        self.mosaic = mosaic
        self.pattern = pattern

    def message(self) -> common_pb2.Image:
        return common_pb2.Image(
            encoding=self._ENCODINGS[self.pattern],
            width=self.mosaic.shape[1],
            height=self.mosaic.shape[0],
            data=np.ascontiguousarray(self.mosaic).tobytes(),
        )


def _image(image: Union[np.ndarray, Bayer]) -> common_pb2.Image:
    """A numpy image (rows x columns x 3 BGR, or rows x columns grey; 8-bit) or a Bayer mosaic
    as a raw Image."""
    if isinstance(image, Bayer):
        return image.message()
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise ValueError("image must be a numpy uint8 array (BGR or grey) or a rovis.Bayer")
    if image.ndim == 3 and image.shape[2] == 3:
        encoding = common_pb2.IMAGE_ENCODING_RAW_BGR8
    elif image.ndim == 2:
        encoding = common_pb2.IMAGE_ENCODING_RAW_GRAY8
    else:
        raise ValueError(f"image must be HxWx3 (BGR) or HxW (grey), got shape {image.shape}")
    return common_pb2.Image(
        encoding=encoding,
        width=image.shape[1],
        height=image.shape[0],
        data=np.ascontiguousarray(image).tobytes(),
    )


def _source(camera: Optional[str], image: Optional[np.ndarray], eye: str) -> common_pb2.FrameSource:
    if (camera is None) == (image is None):
        raise ValueError("give either camera (an id) or image (a numpy array), not both")
    if image is not None:
        return common_pb2.FrameSource(image=_image(image))
    return common_pb2.FrameSource(camera=_camera_ref(camera, eye))


def _eye(eye: str) -> int:
    if eye not in _EYES:
        raise ValueError(f"eye must be 'left' or 'right', got {eye!r}")
    return _EYES[eye]


def _camera_ref(camera: str, eye: str) -> common_pb2.CameraRef:
    return common_pb2.CameraRef(camera_id=camera, eye=_eye(eye))


class Rovis:
    """A connection to rovisd at `address` (host:port).

    `token` is the server's bearer token when it requires one; `ca_cert` the path of the CA
    certificate (PEM) that signed the server's when it serves TLS; `client_cert` and
    `client_key` this client's certificate and key (PEM) when the server requires one (its
    `tls.client_ca_path`). `reason` says why this connection's calls change what they change:
    the server's audit trail keeps it with each change. Calls wait at most `timeout` seconds;
    a refusal raises RovisError (`code` PERMISSION_DENIED when the token's role may not make
    the call).
    """

    def __init__(
        self,
        address: str = "127.0.0.1:50051",
        token: Optional[str] = None,
        ca_cert: Optional[Union[str, Path]] = None,
        timeout: float = 30.0,
        client_cert: Optional[Union[str, Path]] = None,
        client_key: Optional[Union[str, Path]] = None,
        reason: Optional[str] = None,
    ) -> None:
        if "://" in address:
            raise ValueError(f"address is host:port, without a scheme (got {address!r})")
        options = [
            ("grpc.max_receive_message_length", _MAX_MESSAGE_BYTES),
            ("grpc.max_send_message_length", _MAX_MESSAGE_BYTES),
        ]
        if (client_cert is None) != (client_key is None):
            raise ValueError("client_cert and client_key go together")
        if client_cert is not None and ca_cert is None:
            raise ValueError("a client certificate needs TLS: give ca_cert too")
        if ca_cert is not None:
            credentials = grpc.ssl_channel_credentials(
                root_certificates=Path(ca_cert).read_bytes(),
                private_key=Path(client_key).read_bytes() if client_key else None,
                certificate_chain=Path(client_cert).read_bytes() if client_cert else None,
            )
            self._channel = grpc.secure_channel(address, credentials, options=options)
        else:
            self._channel = grpc.insecure_channel(address, options=options)
        self._metadata = [("authorization", f"Bearer {token}")] if token else []
        if reason:
            # Percent-encoded: metadata is ASCII, the server decodes it back to the same text.
            self._metadata.append(("x-rovis-reason", quote(reason, safe=" !\"#$&'()*+,-./:;<=>?@[]^_`{|}~")))
        self._timeout = timeout
        self._cameras = camera_pb2_grpc.CameraServiceStub(self._channel)
        self._vision = vision_pb2_grpc.VisionServiceStub(self._channel)
        self._inspection = inspection_pb2_grpc.InspectionServiceStub(self._channel)
        self._audit = audit_pb2_grpc.AuditServiceStub(self._channel)
        self._scene = scene_pb2_grpc.SceneServiceStub(self._channel)

    def __enter__(self) -> "Rovis":
        return self

    def __exit__(self, *_exc) -> None:
        self.close()

    def close(self) -> None:
        self._channel.close()

    def _call(self, method, request):
        try:
            return method(request, timeout=self._timeout, metadata=self._metadata)
        except grpc.RpcError as error:
            raise RovisError.from_rpc(error) from None

    def _stream(self, method, request) -> Iterator:
        # Streams run until they end or the caller stops iterating (which cancels them).
        responses = method(request, metadata=self._metadata)
        try:
            for response in responses:
                yield response
        except grpc.RpcError as error:
            raise RovisError.from_rpc(error) from None
        finally:
            responses.cancel()

    # Cameras

    def cameras(self) -> List[Camera]:
        response = self._call(self._cameras.ListCameras, camera_pb2.ListCamerasRequest())
        return [Camera.of(info) for info in response.cameras]

    def frame(self, camera: str, eye: str = "left") -> np.ndarray:
        """The camera's newest frame of one eye, rows x columns x 3 (BGR, uint8)."""
        request = camera_pb2.GetFrameRequest(
            camera_id=camera,
            eye=_eye(eye),
            encoding=common_pb2.IMAGE_ENCODING_RAW_BGR8,
        )
        image = self._call(self._cameras.GetFrame, request).frame.images[0].image
        pixels = np.frombuffer(image.data, dtype=np.uint8)
        return pixels.reshape(image.height, image.width, 3)

    # ROVIS: segmentation, recognition, 3D

    def segment(
        self,
        camera: Optional[str] = None,
        image: Optional[np.ndarray] = None,
        roi: Sequence[int] = (),
        width: int = 0,
        eye: str = "left",
    ) -> Segmentation:
        """The closed-loop segmentation of `roi` (x, y, width, height) with each object's class.

        `width` is the hue interval's width (0: the server's, 20)."""
        request = vision_pb2.SegmentAndRecognizeRequest(
            source=_source(camera, image, eye), roi=_rect(roi), width=width
        )
        return Segmentation.of(self._call(self._vision.SegmentAndRecognize, request))

    def roi_from_click(
        self,
        camera: Optional[str] = None,
        image: Optional[np.ndarray] = None,
        click: Tuple[float, float] = (0.0, 0.0),
        margin_px: int = 0,
        eye: str = "left",
    ) -> Roi:
        """The ROI around the object at `click` (x, y), as an HMI click gives it."""
        request = vision_pb2.DefineRoiRequest(
            source=_source(camera, image, eye),
            click=common_pb2.Point2(x=float(click[0]), y=float(click[1])),
            margin_px=margin_px,
        )
        roi = self._call(self._vision.DefineRoi, request).roi
        return (roi.x, roi.y, roi.width, roi.height)

    def reconstruct(
        self,
        camera: str,
        roi: Optional[Sequence[int]] = None,
        click: Optional[Tuple[float, float]] = None,
        robot_pose: Optional[Sequence[float]] = None,
    ) -> List[Object3D]:
        """The recognised objects of `roi` (or around `click`) in 3D, from a stereo camera:
        `reconstruction(...)`'s objects."""
        return self.reconstruction(camera, roi=roi, click=click, robot_pose=robot_pose).objects

    def reconstruction(
        self,
        camera: str,
        roi: Optional[Sequence[int]] = None,
        click: Optional[Tuple[float, float]] = None,
        robot_pose: Optional[Sequence[float]] = None,
        robot_sigma_mm: float = 0.0,
        robot_sigma_deg: float = 0.0,
    ) -> Reconstruction:
        """The objects in 3D with the frames they are in. For a camera on the robot's arm give
        `robot_pose`, base_T_flange when the pair was taken, as (x, y, z, qw, qx, qy, qz) in
        metres and a unit quaternion; the objects then have base-frame positions too."""
        if (roi is None) == (click is None):
            raise ValueError("give either roi or click")
        request = vision_pb2.ReconstructRequest(camera_id=camera)
        if roi is not None:
            request.roi.CopyFrom(_rect(roi))
        else:
            request.click.CopyFrom(common_pb2.Point2(x=float(click[0]), y=float(click[1])))
        if robot_pose is not None:
            if len(robot_pose) != 7:
                raise ValueError("robot_pose is (x, y, z, qw, qx, qy, qz)")
            x, y, z, qw, qx, qy, qz = (float(value) for value in robot_pose)
            request.robot_pose.CopyFrom(
                common_pb2.RobotPose(
                    base_t_flange=common_pb2.Transform(
                        translation=common_pb2.Point3(x=x, y=y, z=z),
                        rotation=common_pb2.Quaternion(w=qw, x=qx, y=qy, z=qz),
                    ),
                    sigma_mm=robot_sigma_mm,
                    sigma_deg=robot_sigma_deg,
                )
            )
        return Reconstruction.of(self._call(self._vision.Reconstruct, request))

    # The World Model's scene

    def scene(self) -> List[SceneObject]:
        """The objects Reconstruct has found, each once however many views saw it, in the
        robot's base frame."""
        answer = self._call(self._scene.GetScene, scene_pb2.GetSceneRequest())
        return [SceneObject.of(object) for object in answer.objects]

    def watch_scene(self) -> Iterator:
        """The scene's changes as SceneChange messages (`change` is "snapshot", "added",
        "updated" or "removed"), a snapshot first; runs until the caller stops iterating."""
        return self._stream(self._scene.WatchScene, scene_pb2.WatchSceneRequest())

    def forget_object(self, id: str) -> SceneObject:
        """Removes one object from the scene (the robot took it); RovisError NOT_FOUND for an
        id the scene has not."""
        answer = self._call(self._scene.ForgetObject, scene_pb2.ForgetObjectRequest(id=id))
        return SceneObject.of(answer.forgotten)

    def clear_scene(self) -> int:
        """Removes every object; how many there were."""
        return self._call(self._scene.ClearScene, scene_pb2.ClearSceneRequest()).removed

    def track(
        self,
        camera: str,
        roi: Sequence[int],
        max_frames: int = 0,
        max_rate_hz: float = 0.0,
        eye: str = "left",
    ) -> Iterator[TrackedFrame]:
        """The closed loop over time: one TrackedFrame per processed frame, with track ids."""
        request = vision_pb2.TrackSegmentationRequest(
            camera=_camera_ref(camera, eye),
            roi=_rect(roi),
            max_frames=max_frames,
            max_rate_hz=max_rate_hz,
        )
        for response in self._stream(self._vision.TrackSegmentation, request):
            yield TrackedFrame.of(response)

    # Assembly inspection

    # Inspection tasks

    def tasks(self) -> List[TaskVersion]:
        """Every task at its active version."""
        response = self._call(self._inspection.ListTasks, inspection_pb2.ListTasksRequest())
        return [TaskVersion.of(info) for info in response.tasks]

    def task_document(self, name: str, version: int = 0) -> str:
        """A version's document as stored (TOML); 0: the active version."""
        request = inspection_pb2.GetTaskRequest(name=name, version=version)
        return self._call(self._inspection.GetTask, request).document

    def put_task(self, document: str, json: bool = False) -> Tuple[TaskVersion, bool]:
        """Stores a task document (TOML, or JSON) as the task's next version, and whether it
        changed anything. A new task's first version is active; a later one is a draft until
        `activate_task`. Every problem of the document raises RovisError with its fields."""
        request = inspection_pb2.PutTaskRequest(
            document=document,
            format=inspection_pb2.TASK_FORMAT_JSON if json else inspection_pb2.TASK_FORMAT_TOML,
        )
        response = self._call(self._inspection.PutTask, request)
        return TaskVersion.of(response.task), response.changed

    def activate_task(self, name: str, version: int) -> TaskVersion:
        """Makes a stored version the task's active one: what every inspection, monitor and
        trigger of version 0 runs from now on."""
        request = inspection_pb2.ActivateTaskRequest(name=name, version=version)
        return TaskVersion.of(self._call(self._inspection.ActivateTask, request).task)

    # The audit trail

    def audit(self, after_id: int = 0) -> List[AuditRecord]:
        """Every record of the audit trail after `after_id`, oldest first (engineer role)."""
        records: List[AuditRecord] = []
        while True:
            request = audit_pb2.ListAuditRecordsRequest(after_id=after_id, limit=1000)
            page = self._call(self._audit.ListAuditRecords, request)
            if not page.records:
                return records
            records.extend(AuditRecord.of(record) for record in page.records)
            after_id = page.next_after_id

    def verify_audit(self) -> Optional[AuditRecord]:
        """The first record whose hash chain breaks, or None when the whole trail holds."""
        answer = self._call(self._audit.VerifyAudit, audit_pb2.VerifyAuditRequest())
        return None if answer.intact else AuditRecord.of(answer.first_broken)

    # The replay archive

    def archived_results(self, task: str = "", failed_only: bool = False) -> List[InspectionResult]:
        """The archived results (every task's for ""), newest first, as they were answered."""
        results: List[InspectionResult] = []
        before_id = 0
        while True:
            request = inspection_pb2.ListArchivedResultsRequest(
                task=task, limit=1000, before_id=before_id, failed_only=failed_only
            )
            page = self._call(self._inspection.ListArchivedResults, request)
            results.extend(InspectionResult.of(record.result) for record in page.results)
            if len(page.results) < 1000:
                return results
            before_id = page.results[-1].result_id

    def replay(self, result_id: int, version: int = 0) -> Replay:
        """Runs an archived result again on its frame: as it ran (version 0), or with another
        stored version of its task (engineer role)."""
        request = inspection_pb2.ReplayInspectionRequest(result_id=result_id, version=version)
        return Replay.of(self._call(self._inspection.ReplayInspection, request))

    def inspect(
        self,
        task: str,
        camera: Optional[str] = None,
        image: Optional[np.ndarray] = None,
        eye: str = "left",
        production: bool = False,
    ) -> InspectionResult:
        """An image's result is a trial (answered, not kept) unless `production` asks for it to
        be judged as the line's verdict."""
        request = inspection_pb2.InspectRequest(
            task=task, source=_source(camera, image, eye), production=production
        )
        return InspectionResult.of(self._call(self._inspection.Inspect, request))

    def inspect_draft(
        self,
        document: str,
        camera: Optional[str] = None,
        image: Optional[np.ndarray] = None,
        eye: str = "left",
        json: bool = False,
    ) -> InspectionResult:
        """Runs a task document (TOML, or JSON) as written without storing it: what a change
        would answer before `put_task`. Checked as put_task checks it (every problem raises
        RovisError with its fields); the result is always a trial, never kept or counted."""
        request = inspection_pb2.InspectRequest(
            draft_document=document,
            draft_format=inspection_pb2.TASK_FORMAT_JSON if json else inspection_pb2.TASK_FORMAT_TOML,
            source=_source(camera, image, eye),
        )
        return InspectionResult.of(self._call(self._inspection.Inspect, request))

    def monitor(
        self,
        task: str,
        camera: str,
        max_results: int = 0,
        max_rate_hz: float = 0.0,
        on_trigger: bool = False,
        eye: str = "left",
    ) -> Iterator[InspectionResult]:
        """Online monitoring: a result per inspected frame (or per Trigger) until stopped."""
        request = inspection_pb2.MonitorInspectionsRequest(
            task=task,
            camera=_camera_ref(camera, eye),
            max_results=max_results,
            max_rate_hz=max_rate_hz,
            on_trigger=on_trigger,
        )
        for response in self._stream(self._inspection.MonitorInspections, request):
            yield InspectionResult.of(response)
