"""rovisd's OPC UA server as a PLC and an MES see it, through asyncua: the address space,
the log-in rules, the methods with their results and refusals, and the ResultReady event."""

import asyncio
import json
import urllib.request

import pytest
from asyncua import ua
from asyncua.common.events import get_filter_from_event_type

from conftest import NAMESPACE, OPERATOR, VIEWER, session, trust_rejected_certificates, wait_until
from rovis import Rovis

WORKCELL_TASKS = {"screw", "housing", "bulb_holder", "lwr_drive"}
# The bottle in the synthetic fridge (the Python client's tests use the same).
BOTTLE_ROI = [345, 86, 309, 539]


def run(coroutine):
    return asyncio.run(coroutine)


async def vision_system(client):
    ns = await client.get_namespace_index(NAMESPACE)
    return ns, client.get_node(f"ns={ns};s=VisionSystem")


async def read(client, ns, node_id):
    return await client.get_node(f"ns={ns};s={node_id}").read_value()


def roi(values):
    return ua.Variant(values, ua.VariantType.Int32)


class Events:
    def __init__(self):
        self.received = []

    def event_notification(self, event):
        self.received.append(event)


async def subscribe_results(client, ns, system):
    """ResultReady events with every field; the where clause is OfType (async-opcua 0.19 does not
    compare NodeIds in InList, asyncua's default)."""
    event_type = client.get_node(f"ns={ns};s=ResultReadyEventType")
    event_filter = await get_filter_from_event_type([event_type])
    event_filter.WhereClause = ua.ContentFilter(
        Elements=[
            ua.ContentFilterElement(
                FilterOperator=ua.FilterOperator.OfType,
                FilterOperands=[ua.LiteralOperand(Value=ua.Variant(event_type.nodeid))],
            )
        ]
    )
    events = Events()
    subscription = await client.create_subscription(50, events)
    await subscription.subscribe_events(system, event_type, evfilter=event_filter)
    return events


async def next_event(events, matching, patience=60.0):
    for _ in range(int(patience / 0.05)):
        found = [event for event in events.received if matching(event)]
        if found:
            return found[0]
        await asyncio.sleep(0.05)
    raise AssertionError("no matching ResultReady event")


@pytest.fixture(scope="session")
def trusted(server, client_certificate):
    """The client's certificate, refused at first and trusted the way an engineer trusts it."""

    async def attempt():
        async with session(server, client_certificate):
            pass

    with pytest.raises(Exception):
        run(attempt())
    assert trust_rejected_certificates(server) == 1
    run(attempt())
    return client_certificate


def test_the_address_space_has_the_vision_system_with_its_state_and_recipes(server):
    async def check():
        async with session(server) as client:
            ns, system = await vision_system(client)
            names = {(await child.read_browse_name()).Name for child in await system.get_children()}
            assert {
                "VisionStateMachine",
                "RecipeManagement",
                "ResultManagement",
                "Trigger",
                "Inspect",
                "SegmentAndRecognize",
                "Reconstruct",
            } <= names, names
            state = client.get_node(f"ns={ns};s=VisionSystem.VisionStateMachine.CurrentState")
            for _ in range(600):
                if (await state.read_value()).Text == "Operational":
                    break
                await asyncio.sleep(0.1)
            assert (await state.read_value()).Text == "Operational"
            assert await read(client, ns, "VisionSystem.VisionStateMachine.Reason") == ""
            recipes = await read(client, ns, "VisionSystem.RecipeManagement.Recipes")
            versions = await read(client, ns, "VisionSystem.RecipeManagement.RecipeVersions")
            assert WORKCELL_TASKS <= set(recipes), recipes
            assert len(versions) == len(recipes) and all(version >= 1 for version in versions)
            assert await read(client, ns, "VisionSystem.RecipeManagement.ActiveRecipe") == ""

    run(check())


def test_a_user_needs_a_trusted_certificate_and_the_right_password(server, trusted, folder):
    async def log_in(password):
        async with session(server, trusted, password=password) as client:
            return await client.get_namespace_index(NAMESPACE)

    assert run(log_in("line-7-secret")) >= 1
    with pytest.raises(Exception) as refused:
        run(log_in("wrong"))
    assert "BadUserAccessDenied" in repr(refused.value) or "BadIdentityTokenRejected" in repr(
        refused.value
    ), repr(refused.value)


def test_inspect_answers_the_verdict_grpc_gives_and_publishes_it(server, trusted):
    async def check():
        async with session(server, trusted) as client:
            ns, system = await vision_system(client)
            events = await subscribe_results(client, ns, system)
            passed, result_id, millis, names, steps_passed, values, reasons = (
                await system.call_method(f"{ns}:Inspect", "screw", "workcell")
            )
            event = await next_event(events, lambda event: event.ResultId == result_id)
            last = {
                field: await read(client, ns, f"VisionSystem.ResultManagement.LastResult.{field}")
                for field in ("Task", "Passed", "ResultId", "StepNames", "Origin", "Source")
            }
            task_passed = await read(client, ns, "VisionSystem.ResultManagement.Results.screw.Passed")
            return passed, result_id, millis, names, steps_passed, values, reasons, event, last, task_passed

    passed, result_id, millis, names, steps_passed, values, reasons, event, last, task_passed = run(check())
    with Rovis(server.grpc) as vision:
        grpc = vision.inspect("screw", camera="workcell")
    assert passed == grpc.passed
    assert names == [step.name for step in grpc.steps]
    assert steps_passed == [step.passed for step in grpc.steps]
    assert len(values) == len(names) == len(reasons) and all(reasons)
    assert result_id > 0 and millis > 0
    assert (event.Task, event.Passed, event.StepNames) == ("screw", passed, names)
    assert event.Origin == "inspect" and event.SourceName == "VisionSystem"
    assert last["ResultId"] >= result_id and last["Task"] == "screw"
    assert task_passed == passed


def test_trigger_runs_the_active_recipe_and_the_result_carries_the_label(server, trusted):
    async def check():
        async with session(server, trusted) as client:
            ns, system = await vision_system(client)
            recipes = client.get_node(f"ns={ns};s=VisionSystem.RecipeManagement")
            with pytest.raises(ua.uaerrors.BadInvalidState):
                await system.call_method(f"{ns}:Trigger", "workcell", "SN-0")
            await recipes.call_method(f"{ns}:PrepareRecipe", "housing", ua.Variant(0, ua.VariantType.UInt32))
            # Prepared, not active.
            assert await read(client, ns, "VisionSystem.RecipeManagement.ActiveRecipe") == ""
            await recipes.call_method(f"{ns}:ActivateRecipe", "housing", ua.Variant(0, ua.VariantType.UInt32))
            for _ in range(100):
                if await read(client, ns, "VisionSystem.RecipeManagement.ActiveRecipe") == "housing":
                    break
                await asyncio.sleep(0.05)
            assert await read(client, ns, "VisionSystem.RecipeManagement.ActiveRecipe") == "housing"
            assert await read(client, ns, "VisionSystem.RecipeManagement.ActiveRecipeVersion") >= 1
            events = await subscribe_results(client, ns, system)
            trigger_ids = []
            for label in ("SN-41", "SN-42"):
                trigger_id, monitors = await system.call_method(f"{ns}:Trigger", "workcell", label)
                assert monitors == 1
                trigger_ids.append(trigger_id)
            results = [
                await next_event(events, lambda event, id=id: event.TriggerId == id)
                for id in trigger_ids
            ]
            label = await read(client, ns, "VisionSystem.ResultManagement.Results.housing.Label")
            return trigger_ids, results, label

    trigger_ids, results, label = run(check())
    assert trigger_ids[1] == trigger_ids[0] + 1
    assert [event.Label for event in results] == ["SN-41", "SN-42"]
    assert all(event.Task == "housing" and event.Origin == "trigger" for event in results)
    assert label == "SN-42"


def test_segment_and_reconstruct_find_the_bottle(server, trusted):
    async def check():
        async with session(server, trusted) as client:
            ns, system = await vision_system(client)
            classes, confidences, boxes = await system.call_method(
                f"{ns}:SegmentAndRecognize", "bumblebee", roi(BOTTLE_ROI)
            )
            placed = await system.call_method(f"{ns}:Reconstruct", "bumblebee", roi(BOTTLE_ROI))
            return classes, confidences, boxes, placed

    classes, confidences, boxes, placed = run(check())
    names, positions, heights, widths, sigmas, covariances, frame, base, base_covariances, why = placed
    assert "bottle" in classes, classes
    assert len(boxes) == 4 * len(classes) and len(confidences) == len(classes)
    bottle = classes.index("bottle")
    x, y, width, height = boxes[4 * bottle : 4 * bottle + 4]
    assert BOTTLE_ROI[0] <= x and x + width <= BOTTLE_ROI[0] + BOTTLE_ROI[2] and height > width
    assert "bottle" in names, names
    index = names.index("bottle")
    assert len(positions) == 3 * len(names)
    z = positions[3 * index + 2]
    assert 0.3 < z < 3.0, positions
    assert 0.05 < heights[index] < 0.5 and sigmas[index] > 0
    # Each position's covariance: 3x3, its z variance the depth's σ squared.
    assert len(covariances) == 9 * len(names)
    assert abs(covariances[9 * index + 8] - sigmas[index] ** 2) < 1e-12
    assert frame == "bumblebee_optical"
    # The camera has no hand-eye mount: no base-frame positions, and the reason says what to do.
    assert not base and not base_covariances, base
    assert "hand-eye" in why, why


def test_bad_arguments_get_an_opc_ua_status_and_change_nothing(server, trusted):
    async def check():
        async with session(server, trusted) as client:
            ns, system = await vision_system(client)
            recipes = client.get_node(f"ns={ns};s=VisionSystem.RecipeManagement")
            method = lambda name: f"{ns}:{name}"  # noqa: E731
            version = ua.Variant(0, ua.VariantType.UInt32)
            before = await read(client, ns, "VisionSystem.RecipeManagement.ActiveRecipe")
            with pytest.raises(ua.uaerrors.BadNotFound):
                await system.call_method(method("Inspect"), "no_such_task", "workcell")
            with pytest.raises(ua.uaerrors.BadNotFound):
                await system.call_method(method("Inspect"), "screw", "no_such_camera")
            with pytest.raises(ua.uaerrors.BadInvalidArgument):
                await system.call_method(method("Inspect"), ua.Variant(7, ua.VariantType.Int32), "workcell")
            with pytest.raises(ua.uaerrors.BadArgumentsMissing):
                await system.call_method(method("Inspect"), "screw")
            with pytest.raises(ua.uaerrors.BadNotFound):
                await recipes.call_method(method("ActivateRecipe"), "no_such_task", version)
            with pytest.raises(ua.uaerrors.BadInvalidArgument):
                await recipes.call_method(method("ActivateRecipe"), "screw", "latest")
            with pytest.raises(ua.uaerrors.BadInvalidArgument):
                await system.call_method(method("SegmentAndRecognize"), "bumblebee", roi([1, 2, 3]))
            with pytest.raises(ua.uaerrors.BadInvalidArgument):
                await system.call_method(method("SegmentAndRecognize"), "bumblebee", roi([0, 0, 0, 50]))
            with pytest.raises(ua.uaerrors.BadInvalidArgument):
                await system.call_method(method("SegmentAndRecognize"), "bumblebee", roi([-5, 0, 10, 10]))
            with pytest.raises(ua.uaerrors.BadInvalidArgument):
                # The workcell camera is mono: no stereo pair (INVALID_ARGUMENT over gRPC too).
                await system.call_method(method("Reconstruct"), "workcell", roi([0, 0, 100, 100]))
            with pytest.raises(ua.uaerrors.BadInvalidArgument):
                await system.call_method(method("Trigger"), "workcell", "x" * 129)
            after = await read(client, ns, "VisionSystem.RecipeManagement.ActiveRecipe")
            return before, after

    before, after = run(check())
    assert before == after


def test_calls_beyond_the_servers_limit_are_shed_with_bad_resource_unavailable(server, trusted):
    """The server admits 2 requests at a time (its config): of 8 Inspect calls at once some are
    answered and the rest shed at once, not queued into timeouts."""

    async def check():
        async with session(server, trusted) as client:
            ns, system = await vision_system(client)
            calls = [system.call_method(f"{ns}:Inspect", "housing", "workcell") for _ in range(8)]
            return await asyncio.gather(*calls, return_exceptions=True)

    outcomes = run(check())
    shed = [o for o in outcomes if isinstance(o, ua.uaerrors.BadResourceUnavailable)]
    answered = [o for o in outcomes if isinstance(o, list)]
    assert len(shed) + len(answered) == len(outcomes), outcomes
    assert shed and answered, outcomes
    metrics = server.metrics()
    assert 'rovis_opcua_calls_total{method="Inspect",status="BadResourceUnavailable"}' in metrics
    assert 'rovis_requests_shed_total{protocol="opcua"}' in metrics


def test_a_deleted_tasks_result_object_leaves_the_address_space(server, trusted):
    """A PLC browsing Results sees only the tasks there are: DeleteTask (here over HTTP, as the
    HMI calls it) removes the task's result object with its variables."""
    def http(method, path, body=None):
        request = urllib.request.Request(server.http + path, data=body, method=method)
        if body is not None:
            request.add_header("content-type", "text/plain")
        with urllib.request.urlopen(request, timeout=60) as response:
            return response.status

    screw = urllib.request.urlopen(server.http + "/v1/tasks/screw", timeout=60).read()
    document = json.loads(screw)["document"].replace('name = "screw"', 'name = "short_lived"')
    assert http("PUT", "/v1/tasks/short_lived", document.encode()) == 200

    async def inspect_then_browse():
        async with session(server, trusted) as client:
            ns, system = await vision_system(client)
            await system.call_method(f"{ns}:Inspect", "short_lived", "workcell")
            return await read(client, ns, "VisionSystem.ResultManagement.Results.short_lived.Task")

    assert run(inspect_then_browse()) == "short_lived"

    async def browse():
        async with session(server, trusted) as client:
            ns, _ = await vision_system(client)
            results = client.get_node(f"ns={ns};s=VisionSystem.ResultManagement.Results")
            names = [(await child.read_browse_name()).Name for child in await results.get_children()]
            return names

    assert "short_lived" in run(browse())
    assert http("DELETE", "/v1/tasks/short_lived") == 200
    wait_until(lambda: "short_lived" not in run(browse()), "the deleted task's result object to go")


def test_activate_recipe_with_a_version_makes_it_the_tasks_active_version(server, trusted):
    """A PLC that activates recipe version N makes N what every version-0 caller runs (gRPC
    Inspect here), as ActivateTask does; a version the task does not keep is BadNotFound and
    changes nothing."""
    screw = json.loads(urllib.request.urlopen(server.http + "/v1/tasks/screw", timeout=60).read())
    document = screw["document"].replace('name = "screw"', 'name = "screw_recipe"')
    put = urllib.request.Request(
        server.http + "/v1/tasks/screw_recipe", data=document.encode(), method="PUT"
    )
    with urllib.request.urlopen(put, timeout=60) as response:
        assert json.loads(response.read())["task"]["version"] == 1
    stricter = document.replace("max = 320", "max = 300")
    put = urllib.request.Request(
        server.http + "/v1/tasks/screw_recipe", data=stricter.encode(), method="PUT"
    )
    with urllib.request.urlopen(put, timeout=60) as response:
        stored = json.loads(response.read())["task"]
    assert (stored["version"], stored["activeVersion"]) == (2, 1)

    def active_version():
        with Rovis(server.grpc) as vision:
            return vision.inspect("screw_recipe", camera="workcell").version

    assert active_version() == 1

    async def activate(version):
        async with session(server, trusted) as client:
            ns, _ = await vision_system(client)
            recipes = client.get_node(f"ns={ns};s=VisionSystem.RecipeManagement")
            await recipes.call_method(
                f"{ns}:ActivateRecipe", "screw_recipe", ua.Variant(version, ua.VariantType.UInt32)
            )

    with pytest.raises(ua.uaerrors.BadNotFound):
        run(activate(7))
    assert active_version() == 1
    run(activate(2))
    assert active_version() == 2


def test_a_trial_is_never_published_as_the_lines_result(server, trusted):
    """An Inspect with overrides (here over HTTP, as an engineer tries a tolerance) is answered
    as a trial and raises no ResultReady event: the first event after it is the production
    inspection that follows, and LastResult is that one."""
    trial_request = json.dumps(
        {
            "source": {"camera": {"cameraId": "workcell"}},
            "overrides": [{"step": "height", "parameter": "max", "value": "10000"}],
        }
    ).encode()

    async def check():
        async with session(server, trusted) as client:
            ns, system = await vision_system(client)
            events = await subscribe_results(client, ns, system)
            request = urllib.request.Request(
                server.http + "/v1/inspect/screw", data=trial_request, method="POST"
            )
            request.add_header("content-type", "application/json")
            with urllib.request.urlopen(request, timeout=60) as response:
                trial = json.loads(response.read())
            production = await system.call_method(f"{ns}:Inspect", "screw", "workcell")
            first = await next_event(events, lambda event: True)
            last = await read(client, ns, "VisionSystem.ResultManagement.LastResult.ResultId")
            return trial, production[1], first, last

    trial, result_id, first, last = run(check())
    assert trial["trial"] is True and "height.max" in trial["trialReason"]
    assert int(trial.get("resultId", 0)) == 0
    assert first.ResultId == result_id and last == result_id


def test_each_user_may_call_what_its_role_allows_and_a_refusal_changes_nothing(server, trusted):
    """The role table of gRPC and HTTP holds for OPC UA users: a viewer may read but not
    inspect; an operator may inspect and select the active recipe (ActivateRecipe with version
    0) but not make another version the active one, which stays as it was."""
    document = json.loads(urllib.request.urlopen(server.http + "/v1/tasks/screw", timeout=60).read())[
        "document"
    ].replace('name = "screw"', 'name = "screw_roles"')
    for text in [document, document.replace("max = 320", "max = 300")]:
        put = urllib.request.Request(
            server.http + "/v1/tasks/screw_roles", data=text.encode(), method="PUT"
        )
        urllib.request.urlopen(put, timeout=60).close()

    async def call(user, method, *arguments):
        async with session(server, trusted, user=user[0], password=user[1]) as client:
            ns, system = await vision_system(client)
            folder = "RecipeManagement" if "Recipe" in method else None
            node = client.get_node(f"ns={ns};s=VisionSystem.{folder}") if folder else system
            assert await read(client, ns, "VisionSystem.VisionStateMachine.CurrentState") is not None
            return await node.call_method(f"{ns}:{method}", *arguments)

    def active_version():
        task = json.loads(
            urllib.request.urlopen(server.http + "/v1/tasks/screw_roles", timeout=60).read()
        )["task"]
        return task["activeVersion"]

    with pytest.raises(ua.uaerrors.BadUserAccessDenied):
        run(call(VIEWER, "Inspect", "screw_roles", "workcell"))
    run(call(OPERATOR, "Inspect", "screw_roles", "workcell"))
    with pytest.raises(ua.uaerrors.BadUserAccessDenied):
        run(call(OPERATOR, "ActivateRecipe", "screw_roles", ua.Variant(2, ua.VariantType.UInt32)))
    assert active_version() == 1
    run(call(OPERATOR, "ActivateRecipe", "screw_roles", ua.Variant(0, ua.VariantType.UInt32)))
    assert active_version() == 1
    assert 'rovis_permission_denied_total{operation="ActivateTask"} 1' in server.metrics()


ARCHIVED_TASK = """name = "archived"
[archive]
keep = "all"
[[steps]]
name = "blobs"
kind = "blob_count"
region = [0, 0, 64, 64]
min_area_px = 10
min_count = 0
max_count = 100000
"""


def test_result_management_serves_archived_results_by_id_and_by_filter(server, trusted):
    """OPC 40100's GetResultById and GetResultListFiltered over the replay archive: a task that
    archives every result is inspected twice from the PLC, and both results come back by id
    and by filter, newest first, with the paging and refusals a PLC program relies on."""
    with Rovis(server.grpc) as vision:
        vision.put_task(ARCHIVED_TASK)

    async def check():
        async with session(server, trusted) as client:
            ns, system = await vision_system(client)
            results = client.get_node(f"ns={ns};s=VisionSystem.ResultManagement")
            inspected = [await system.call_method(f"{ns}:Inspect", "archived", "bumblebee") for _ in range(2)]
            ids = [str(answer[1]) for answer in inspected]
            any_state = ua.Variant(0, ua.VariantType.Int32)
            timeout = ua.Variant(0, ua.VariantType.Int32)
            unsigned = lambda number: ua.Variant(number, ua.VariantType.UInt32)  # noqa: E731

            async def listed(state=any_state, part="", task="archived", most=0, start=0):
                return await results.call_method(
                    f"{ns}:GetResultListFiltered", state, part, task, unsigned(most), unsigned(start), timeout
                )

            # The writer archives off the inspection path: both are there soon after.
            for _ in range(600):
                if set(ids) <= set((await listed())[3]):
                    break
                await asyncio.sleep(0.1)
            every = await listed()
            first_page = await listed(most=1)
            second_page = await listed(most=1, start=1)
            failed = await listed(state=ua.Variant(2, ua.VariantType.Int32))
            by_id = await results.call_method(f"{ns}:GetResultById", ids[0], timeout)
            refusals = []
            for arguments in (("abc", timeout), ("987654321", timeout)):
                try:
                    await results.call_method(f"{ns}:GetResultById", *arguments)
                except ua.UaStatusCodeError as error:
                    refusals.append(type(error).__name__)
            try:
                await listed(state=ua.Variant(7, ua.VariantType.Int32))
            except ua.UaStatusCodeError as error:
                refusals.append(type(error).__name__)
            return inspected, ids, every, first_page, second_page, failed, by_id, refusals

    inspected, ids, every, first_page, second_page, failed, by_id, refusals = run(check())
    complete, count, handle, result_ids, tasks, versions, passed, times, error = every
    archive_metrics = [line for line in server.metrics().splitlines() if line.startswith("rovis_archive")]
    assert complete and count == 2 and handle == 0 and error == 0, (ids, every, archive_metrics)
    assert result_ids == [ids[1], ids[0]], "newest first"
    assert tasks == ["archived", "archived"] and versions == [1, 1] and passed == [True, True]
    assert all(time.year >= 2026 for time in times)
    assert (first_page[0], first_page[1], first_page[3]) == (False, 1, [ids[1]])
    assert (second_page[0], second_page[1], second_page[3]) == (True, 1, [ids[0]])
    assert failed[1] == 0 and failed[3] == []
    task, version, verdict, part, millis, archived, names, steps_passed, values, reasons, error = by_id
    assert (task, version, verdict, archived, error) == ("archived", 1, inspected[0][0], True, 0)
    assert names == inspected[0][3] and steps_passed == inspected[0][4] and reasons == inspected[0][6]
    assert millis == pytest.approx(inspected[0][2])
    assert refusals == ["BadInvalidArgument", "BadNotFound", "BadInvalidArgument"]
