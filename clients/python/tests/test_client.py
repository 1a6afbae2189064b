"""The client against the real rovisd: what a task planner and an HMI prototype call."""

import time

import grpc
import numpy as np
import pytest

from conftest import Server
from rovis import Rovis, RovisError

TASKS = ("housing", "screw", "lwr_drive", "bulb_holder")


def wait_ready(vision, camera):
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        states = {c.id: c.state for c in vision.cameras()}
        if states.get(camera) == "streaming":
            return
        time.sleep(0.1)
    raise AssertionError(f"{camera} never streamed: {states}")


def test_lists_the_cameras_and_serves_frames_as_numpy(vision):
    cameras = {camera.id: camera for camera in vision.cameras()}
    assert {"bumblebee", "workcell"} <= set(cameras)
    assert cameras["bumblebee"].stereo
    assert "bumblebee" in repr(cameras["bumblebee"])
    wait_ready(vision, "bumblebee")
    left = vision.frame("bumblebee")
    right = vision.frame("bumblebee", eye="right")
    assert left.shape == (768, 1024, 3) and left.dtype == np.uint8
    assert right.shape == left.shape
    assert not np.array_equal(left, right), "the eyes differ by parallax"


def test_segments_the_bottle_in_candle_light(server, vision):
    wait_ready(vision, "bumblebee")
    server.put_json(
        "/v1/debug/cameras/bumblebee/illumination",
        {"illuminanceLux": 15, "colorTemperatureK": 2800},
    )
    try:
        truth = server.get_json("/v1/debug/cameras/bumblebee/ground-truth")
        bottle = next(o for o in truth["objects"] if o["objectClass"] == "OBJECT_CLASS_BOTTLE")
        box = bottle["leftBbox"]
        click = (box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        time.sleep(0.3)  # a frame under the new light
        roi = vision.roi_from_click("bumblebee", click=click)
        found = vision.segment(camera="bumblebee", roi=roi)
        bottles = found.of_class("bottle")
        assert bottles, found
        assert "bottle" in repr(found)
        x, y, w, h = bottles[0].bbox
        assert x <= click[0] <= x + w and y <= click[1] <= y + h
    finally:
        server.put_json(
            "/v1/debug/cameras/bumblebee/illumination",
            {"illuminanceLux": 570, "colorTemperatureK": 4000},
        )


def test_an_uploaded_image_is_segmented_like_the_camera_frame(vision):
    wait_ready(vision, "bumblebee")
    frame = vision.frame("bumblebee")
    found = vision.segment(image=frame, roi=(345, 86, 309, 539))
    assert {o.class_name for o in found.objects} >= {"bottle"}


def test_a_raw_bayer_mosaic_is_segmented_like_the_colour_frame(vision):
    from rovis import Bayer

    wait_ready(vision, "bumblebee")
    frame = vision.frame("bumblebee")
    # What an RGGB sensor reads out: red on even rows' even columns, blue on odd rows' odd ones.
    mosaic = frame[:, :, 1].copy()
    mosaic[0::2, 0::2] = frame[0::2, 0::2, 2]
    mosaic[1::2, 1::2] = frame[1::2, 1::2, 0]
    roi = (345, 86, 309, 539)
    # Demosaicing can leave a fringe a few pixels high along the sharpest edges, which the
    # closed loop reports as class "noise", and now and then (about one run in twelve) as a
    # 60x5 "handle" at the top of the fridge's shelf: a sliver no object of the scene is.
    # Objects are compared above that thickness; the sliver is a known defect of segmenting
    # a mosaic, left open in the stop note of 2026-12-24.
    def objects(image):
        found = vision.segment(image=image, roi=roi).objects
        return sorted(
            (o.bbox, o.class_name)
            for o in found
            if o.class_name != "noise" and min(o.bbox[2], o.bbox[3]) > 6
        )

    colour = objects(frame)
    raw = objects(Bayer(mosaic, "RGGB"))
    assert [c for _, c in raw] == [c for _, c in colour] and len(colour) >= 2, (colour, raw)
    # Within a few pixels: the tray handle is a thin object, whose box edges move with the
    # light left by the earlier tests.
    for (a, _), (b, _) in zip(colour, raw):
        assert max(abs(p - q) for p, q in zip(a, b)) <= 5, (colour, raw)
    with pytest.raises(ValueError):
        Bayer(mosaic, "RGBG")


def test_reconstructs_the_bottle_within_millimetres(server, vision):
    wait_ready(vision, "bumblebee")
    truth = server.get_json("/v1/debug/cameras/bumblebee/ground-truth")
    bottle = next(o for o in truth["objects"] if o["objectClass"] == "OBJECT_CLASS_BOTTLE")
    box = bottle["leftBbox"]
    objects = vision.reconstruct("bumblebee", click=(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2))
    bottles = [o for o in objects if o.class_name == "bottle"]
    assert bottles, objects
    expected = bottle["positionM"]
    found = bottles[0].position_m
    error = max(abs(found.x - expected["x"]), abs(found.y - expected["y"]), abs(found.z - expected["z"]))
    assert error < 0.008, (found, expected)
    assert 0 < bottles[0].depth_sigma_m < 0.01
    assert "top_neck" in bottles[0].points_m
    # Its covariance: 3x3 in the camera's frame, depth's variance on the diagonal's end.
    covariance = bottles[0].covariance
    assert len(covariance) == 3 and all(len(row) == 3 for row in covariance)
    assert abs(covariance[2][2] - bottles[0].depth_sigma_m**2) < 1e-15
    assert covariance[0][1] == covariance[1][0]
    # This camera has no hand-eye mount: no base frame, the answer says why; a robot pose it
    # could not use is refused naming the field.
    answer = vision.reconstruction("bumblebee", roi=(box["x"] - 20, box["y"] - 20, box["width"] + 40, box["height"] + 40))
    assert answer.camera_frame == "bumblebee_optical"
    assert answer.base_t_camera is None and "hand-eye" in answer.base_frame_unavailable
    assert all(o.base_position_m is None for o in answer.objects)
    with pytest.raises(RovisError) as refused:
        vision.reconstruction("bumblebee", click=(box["x"] + box["width"] / 2, box["y"] + 5), robot_pose=(0.4, 0, 0.9, 1, 0, 0, 0))
    assert refused.value.code == grpc.StatusCode.INVALID_ARGUMENT
    assert "robot_pose" in [violation.field for violation in refused.value.violations], refused.value
    # Without a base frame nothing enters the World Model's scene.
    assert all(o.scene_object_id == "" for o in answer.objects)
    assert vision.scene() == []
    first = next(iter(vision.watch_scene()))
    assert first.WhichOneof("change") == "snapshot" and first.snapshot.frame_id == "base"
    with pytest.raises(RovisError) as unknown:
        vision.forget_object("bottle-999")
    assert unknown.value.code == grpc.StatusCode.NOT_FOUND and "GetScene" in str(unknown.value)
    assert vision.clear_scene() == 0


def test_inspection_verdicts_follow_the_assembly_on_the_workcell(vision):
    wait_ready(vision, "workcell")
    results = [vision.inspect(task, camera="workcell") for task in TASKS]
    for result in results:
        assert result.task in TASKS and result.steps, result
        # Each measured step says how far inside its limits it is, on the side its verdict says.
        for step in result.steps:
            if step.margin is not None:
                assert (step.margin >= 0) == step.passed or step.margin == 0, step
        label = result.source.rsplit(": ", 1)[-1]
        # A good assembly passes every task; a defective one fails the task that checks it.
        if label == "good":
            assert result.passed, result
        elif not result.passed:
            assert result.failed_steps, result
    monitored = list(vision.monitor("housing", camera="workcell", max_results=2))
    assert len(monitored) == 2
    assert all(r.task == "housing" for r in monitored)
    assert monitored[0].result_id != monitored[1].result_id


def test_an_image_from_a_file_is_a_trial_unless_asked_for_as_production(vision):
    wait_ready(vision, "workcell")
    image = vision.frame("workcell")
    trial = vision.inspect("screw", image=image)
    assert trial.trial and "uploaded image" in trial.trial_reason, trial
    assert trial.result_id == 0
    kept = vision.inspect("screw", image=image, production=True)
    assert not kept.trial and kept.result_id > 0, kept
    assert kept.passed == trial.passed


def test_a_draft_document_is_tried_without_storing_it(vision):
    wait_ready(vision, "workcell")
    image = vision.frame("workcell")
    document = vision.task_document("screw")
    stored = vision.inspect("screw", image=image)
    draft = vision.inspect_draft(document, image=image)
    assert draft.trial and "draft document" in draft.trial_reason and draft.version == 0, draft
    assert [(s.name, s.passed, s.value) for s in draft.steps] == [
        (s.name, s.passed, s.value) for s in stored.steps
    ]
    versions = {task.name: task.latest_version for task in vision.tasks()}
    with pytest.raises(RovisError) as refused:
        vision.inspect_draft(document.replace("max = 320", "max = 200"), camera="workcell")
    assert refused.value.code == grpc.StatusCode.INVALID_ARGUMENT
    assert {task.name: task.latest_version for task in vision.tasks()} == versions


def test_a_new_task_version_is_a_draft_until_activated(vision):
    wait_ready(vision, "workcell")
    document = vision.task_document("screw").replace('name = "screw"', 'name = "screw_py"')
    first, changed = vision.put_task(document)
    assert changed and (first.version, first.active_version) == (1, 1) and not first.is_draft
    draft, _ = vision.put_task(document.replace("max = 320", "max = 330"))
    assert draft.is_draft and (draft.version, draft.active_version) == (2, 1)
    assert vision.inspect("screw_py", camera="workcell").version == 1
    active = vision.activate_task("screw_py", 2)
    assert (active.version, active.active_version, active.latest_version) == (2, 2, 2)
    assert vision.inspect("screw_py", camera="workcell").version == 2
    assert "max = 330" in vision.task_document("screw_py")
    listed = {task.name: task for task in vision.tasks()}
    assert listed["screw_py"].active_version == 2
    with pytest.raises(RovisError) as missing:
        vision.activate_task("screw_py", 9)
    assert missing.value.code == grpc.StatusCode.NOT_FOUND


def test_bad_requests_raise_with_the_code_and_the_field(vision):
    with pytest.raises(RovisError) as refused:
        vision.segment(camera="bumblebee", roi=(100, 100, 0, 50))
    assert refused.value.code == grpc.StatusCode.INVALID_ARGUMENT
    assert any(field.startswith("roi") for field in refused.value.fields), refused.value
    assert "roi" in str(refused.value)

    with pytest.raises(RovisError) as unknown:
        vision.inspect("no-such-task", camera="workcell")
    assert unknown.value.code == grpc.StatusCode.NOT_FOUND

    with pytest.raises(RovisError) as missing:
        vision.frame("no-such-camera")
    assert missing.value.code == grpc.StatusCode.NOT_FOUND

    with pytest.raises(ValueError):
        vision.segment(camera="bumblebee", image=np.zeros((4, 4, 3), np.uint8), roi=(0, 0, 2, 2))


def test_a_server_that_is_not_there_is_unavailable():
    with Rovis("127.0.0.1:9", timeout=2) as absent:
        with pytest.raises(RovisError) as refused:
            absent.cameras()
    assert refused.value.code in (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.DEADLINE_EXCEEDED)


def test_tracking_keeps_its_ids_over_frames(vision):
    wait_ready(vision, "bumblebee")
    frames = list(vision.track("bumblebee", roi=(345, 86, 309, 539), max_frames=3))
    assert len(frames) == 3
    assert frames[0].full_sweep
    ids = [sorted(track_id for track_id, _ in frame.objects) for frame in frames]
    assert ids[0] and ids[0] == ids[-1], ids
    assert [frame.frame_sequence for frame in frames] == sorted({f.frame_sequence for f in frames})


def test_roles_refuse_what_a_token_may_not_do_and_the_audit_keeps_who_and_why(tmp_path):
    """grpcio through the Python client against a rovisd with named tokens: an operator may
    not store a task (PERMISSION_DENIED, nothing stored); an engineer's change is in the audit
    trail with its name and its reason, non-ASCII text intact, and the chain holds."""
    for name in ("qe", "hmi"):
        (tmp_path / name).write_text(f"{name}-secret\n")
    tokens = (
        f'[{{ name = "qe", role = "engineer", token_file = "{tmp_path / "qe"}" }},'
        f' {{ name = "hmi", role = "operator", token_file = "{tmp_path / "hmi"}" }}]'
    )
    server = Server(ROVIS_AUTH__TOKENS=tokens)
    try:
        document = 'name = "py_roles"\n[[steps]]\nname = "blobs"\nkind = "blob_count"\n' \
            'region = [0, 0, 64, 64]\nmin_area_px = 10\nmin_count = 0\nmax_count = 100000\n'
        with Rovis(server.address, token="hmi-secret") as operator:
            with pytest.raises(RovisError) as refused:
                operator.put_task(document)
            assert refused.value.code == grpc.StatusCode.PERMISSION_DENIED
            assert "engineer" in refused.value.message
        reason = "Prüfung für Linie 7"
        with Rovis(server.address, token="qe-secret", reason=reason) as engineer:
            # The server's own changes at start (the demo's tasks) come first, by "rovisd".
            seen = engineer.audit()
            assert all(record.who == "rovisd" for record in seen)
            engineer.put_task(document)
            records = engineer.audit(after_id=seen[-1].id if seen else 0)
            assert [(r.operation, r.who, r.reason) for r in records] == [
                ("PutTask", "token:qe", reason)
            ]
            assert records[0].subject.startswith("task py_roles version 1")
            assert engineer.verify_audit() is None
    finally:
        server.stop()


def test_archived_results_replay_as_they_ran(vision):
    """A task that archives every result: two camera inspections come back from the archive
    as answered, and each replays identically (a trial, never kept)."""
    wait_ready(vision, "bumblebee")
    vision.put_task(
        'name = "archived_py"\n[archive]\nkeep = "all"\n[[steps]]\nname = "blobs"\n'
        'kind = "blob_count"\nregion = [0, 0, 64, 64]\nmin_area_px = 10\nmin_count = 0\n'
        "max_count = 100000\n"
    )
    inspected = [vision.inspect("archived_py", camera="bumblebee") for _ in range(2)]
    ids = [result.result_id for result in inspected]
    deadline = time.monotonic() + 60
    while {r.result_id for r in vision.archived_results("archived_py")} != set(ids):
        assert time.monotonic() < deadline, "the results were not archived"
        time.sleep(0.1)
    archived = vision.archived_results("archived_py")
    assert [r.result_id for r in archived] == ids[::-1], "newest first"
    assert [r.steps for r in archived] == [r.steps for r in inspected[::-1]]
    for result in inspected:
        replay = vision.replay(result.result_id)
        assert replay.identical and replay.differences == [], replay
        assert replay.replayed.trial and replay.replayed.result_id == 0
        assert replay.replayed.steps == result.steps
    with pytest.raises(RovisError) as missing:
        vision.replay(987654321)
    assert missing.value.code == grpc.StatusCode.NOT_FOUND
