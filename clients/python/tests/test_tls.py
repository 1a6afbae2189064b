"""The client over mutual TLS: a rovisd that requires client certificates (its
tls.client_ca_path) answers a client with one its CA signed, and refuses one without."""

import datetime
import tempfile
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from rovis import Rovis, RovisError

from conftest import Server


def _name(common_name):
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _write(folder, stem, certificate, key):
    (folder / f"{stem}.pem").write_bytes(certificate.public_bytes(serialization.Encoding.PEM))
    (folder / f"{stem}.key").write_bytes(
        key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
    )


def _issue(folder, stem, ca, ca_key, common_name, usage, names=()):
    key = ec.generate_private_key(ec.SECP256R1())
    now = datetime.datetime.now(datetime.timezone.utc)
    builder = (
        x509.CertificateBuilder()
        .subject_name(_name(common_name))
        .issuer_name(ca.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=1))
        .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
    )
    if names:
        builder = builder.add_extension(
            x509.SubjectAlternativeName([x509.DNSName(name) for name in names]), critical=False
        )
    _write(folder, stem, builder.sign(ca_key, hashes.SHA256()), key)


@pytest.fixture(scope="module")
def pki():
    with tempfile.TemporaryDirectory() as path:
        folder = Path(path)
        ca_key = ec.generate_private_key(ec.SECP256R1())
        now = datetime.datetime.now(datetime.timezone.utc)
        ca = (
            x509.CertificateBuilder()
            .subject_name(_name("rovis test CA"))
            .issuer_name(_name("rovis test CA"))
            .public_key(ca_key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=1))
            .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
            .sign(ca_key, hashes.SHA256())
        )
        _write(folder, "ca", ca, ca_key)
        _issue(folder, "server", ca, ca_key, "localhost", ExtendedKeyUsageOID.SERVER_AUTH, ["localhost"])
        _issue(folder, "planner", ca, ca_key, "planner", ExtendedKeyUsageOID.CLIENT_AUTH)
        yield folder


@pytest.fixture(scope="module")
def mutual_tls_server(pki):
    running = Server(
        ROVIS_TLS__CERT_PATH=str(pki / "server.pem"),
        ROVIS_TLS__KEY_PATH=str(pki / "server.key"),
        ROVIS_TLS__CLIENT_CA_PATH=str(pki / "ca.pem"),
    )
    # The server's certificate names localhost.
    yield "localhost:" + running.address.rsplit(":", 1)[1]
    running.stop()


def test_a_client_certificate_from_the_servers_ca_gets_through(pki, mutual_tls_server):
    with Rovis(
        mutual_tls_server,
        ca_cert=pki / "ca.pem",
        client_cert=pki / "planner.pem",
        client_key=pki / "planner.key",
        timeout=10,
    ) as vision:
        assert "bumblebee" in [camera.id for camera in vision.cameras()]


def test_without_a_client_certificate_the_server_is_unreachable(pki, mutual_tls_server):
    with Rovis(mutual_tls_server, ca_cert=pki / "ca.pem", timeout=10) as vision:
        with pytest.raises(RovisError) as refused:
            vision.cameras()
    assert refused.value.code.name == "UNAVAILABLE", refused.value


def test_a_client_certificate_needs_its_key_and_tls():
    with pytest.raises(ValueError, match="together"):
        Rovis("localhost:1", ca_cert="ca.pem", client_cert="planner.pem")
    with pytest.raises(ValueError, match="needs TLS"):
        Rovis("localhost:1", client_cert="planner.pem", client_key="planner.key")
