"""The real rovisd for the client's tests: the repository's debug build (./dev.sh test builds
it first; ROVISD names another), started on free ports with the embedded demo cameras and a
fresh database, stopped after the session."""

import json
import os
import subprocess
import tempfile
import urllib.request
from pathlib import Path

import pytest

from rovis import Rovis

REPOSITORY = Path(__file__).resolve().parents[3]


class Server:
    """rovisd on free ports; `settings` are ROVIS_SECTION__KEY variables for it."""

    def __init__(self, **settings):
        binary = os.environ.get("ROVISD", str(REPOSITORY / "target" / "debug" / "rovisd"))
        self.data = tempfile.TemporaryDirectory()
        environment = dict(os.environ, ROVIS_LOG__FILTER="warn", **settings)
        self.process = subprocess.Popen(
            [binary, "--grpc-addr", "127.0.0.1:0", "--http-addr", "127.0.0.1:0", "--data-dir", self.data.name],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=environment,
            text=True,
        )
        line = self.process.stdout.readline()
        fields = dict(part.split("=", 1) for part in line.split() if "=" in part)
        if "grpc" not in fields:
            self.process.kill()
            raise RuntimeError(f"rovisd did not start: {line!r}")
        self.grpc = fields["grpc"]
        self.address = self.grpc.split("://", 1)[1]
        self.http = fields["http"]

    def get_json(self, path):
        with urllib.request.urlopen(self.http + path, timeout=30) as response:
            return json.load(response)

    def put_json(self, path, body):
        request = urllib.request.Request(
            self.http + path,
            data=json.dumps(body).encode(),
            method="PUT",
            headers={"content-type": "application/json"},
        )
        with urllib.request.urlopen(request, timeout=30) as response:
            return json.load(response)

    def stop(self):
        self.process.terminate()
        self.process.wait(timeout=60)
        self.data.cleanup()


@pytest.fixture(scope="session")
def server():
    running = Server()
    yield running
    running.stop()


@pytest.fixture
def vision(server):
    with Rovis(server.address) as client:
        yield client
