"""The real rovisd with its OPC UA server on, for asyncua (a foreign client nobody here
wrote): the repository's debug build (./dev.sh test builds it first; ROVISD names another),
started on free ports with the embedded demo cameras, a fresh database and PKI, a PLC user
(engineer), an operator and a viewer, and stopped after the session."""

import asyncio
import contextlib
import os
import shutil
import socket
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

import pytest
from asyncua import Client
from asyncua.crypto import cert_gen
from cryptography.x509.oid import ExtendedKeyUsageOID

REPOSITORY = Path(__file__).resolve().parents[2]
NAMESPACE = "urn:rovis:opcua"
USER, PASSWORD = "plc", "line-7-secret"
# Users with lesser roles than the PLC's (engineer: it activates recipe versions).
OPERATOR, VIEWER = ("line", "line-secret"), ("board", "board-secret")
CLIENT_URI = "urn:rovis:tests:asyncua"


class Server:
    def __init__(self, folder: Path):
        binary = os.environ.get("ROVISD", str(REPOSITORY / "target" / "debug" / "rovisd"))
        self.folder = folder
        self.pki = folder / "pki"
        for name, password in [(USER, PASSWORD), OPERATOR, VIEWER]:
            (folder / f"{name}.password").write_text(password + "\n")
        config = folder / "rovis.toml"
        config.write_text(
            f"""
[log]
filter = "warn"
[server]
# Low, so that the shedding test can fill it with a handful of calls.
max_concurrent_requests = 2
[inspection]
# Failed workcell parts (14 MP) are archived while the tests go on: room for all of them.
archive_queue = 32
[opcua]
enabled = true
listen = "127.0.0.1:0"
security = ["none", "basic256sha256-sign-encrypt"]
allow_anonymous = true
pki_dir = "{self.pki}"
[[opcua.users]]
name = "{USER}"
role = "engineer"
password_file = "{folder / 'plc.password'}"
[[opcua.users]]
name = "{OPERATOR[0]}"
password_file = "{folder / 'line.password'}"
[[opcua.users]]
name = "{VIEWER[0]}"
role = "viewer"
password_file = "{folder / 'board.password'}"
"""
        )
        self.process = subprocess.Popen(
            [binary, "--config", str(config), "--grpc-addr", "127.0.0.1:0",
             "--http-addr", "127.0.0.1:0", "--data-dir", str(folder / "data")],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        line = self.process.stdout.readline()
        fields = dict(part.split("=", 1) for part in line.split() if "=" in part)
        if "opcua" not in fields:
            self.process.kill()
            raise RuntimeError(f"rovisd did not start with OPC UA: {line!r}")
        self.url = fields["opcua"]
        self.grpc = fields["grpc"].removeprefix("http://")
        self.http = fields["http"]

    def metrics(self) -> str:
        with urllib.request.urlopen(self.http + "/metrics", timeout=30) as response:
            return response.read().decode()

    def stop(self):
        self.process.terminate()
        self.process.wait(timeout=60)


@pytest.fixture(scope="session")
def folder():
    with tempfile.TemporaryDirectory() as path:
        yield Path(path)


@pytest.fixture(scope="session")
def server(folder):
    running = Server(folder)
    yield running
    running.stop()


@pytest.fixture(scope="session")
def client_certificate(folder):
    """A client application certificate, as UaExpert or a PLC makes itself."""
    key, cert = folder / "client-key.pem", folder / "client-cert.der"
    asyncio.run(
        cert_gen.setup_self_signed_certificate(
            key, cert, CLIENT_URI, socket.gethostname(),
            [ExtendedKeyUsageOID.CLIENT_AUTH], {"commonName": "rovis asyncua test"},
        )
    )
    return key, cert


@contextlib.asynccontextmanager
async def session(server, certificate=None, user=USER, password=PASSWORD):
    """A session on the secured endpoint as `user` with the client `certificate`, or with none
    an anonymous one on the unsecured endpoint."""
    client = Client(server.url, timeout=30)
    client.application_uri = CLIENT_URI
    if certificate is not None:
        key, cert = certificate
        client.set_user(user)
        client.set_password(password)
        await client.set_security_string(f"Basic256Sha256,SignAndEncrypt,{cert},{key}")
    async with client:
        yield client


def trust_rejected_certificates(server):
    """What a cell's engineer does once per client: move its certificate from rejected to
    trusted."""
    rejected, trusted = server.pki / "rejected", server.pki / "trusted"
    moved = 0
    for certificate in rejected.glob("*.der"):
        shutil.move(str(certificate), trusted / certificate.name)
        moved += 1
    return moved


def wait_until(check, what, patience=60.0):
    deadline = time.monotonic() + patience
    while time.monotonic() < deadline:
        if check():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")
