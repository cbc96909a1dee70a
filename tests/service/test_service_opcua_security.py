"""OPC UA channel security on a server that asks for SignAndEncrypt and trusts one client
certificate: the None policy is not offered, a trusted client is served, an untrusted one is
refused at the secure channel."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from pathlib import Path

import pytest
from asyncua import Client, ua
from asyncua.ua.uaerrors import UaStatusCodeError
from cryptography.x509.oid import ExtendedKeyUsageOID
from fastapi.testclient import TestClient

from service.app import create_app
from service.opcua.nodes import NAMESPACE_URI
from tests.service.conftest import TOKEN, make_settings

CLIENT_URI = "urn:cdpr-tests:opcua-client"
H = {"Authorization": f"Bearer {TOKEN}"}


def _certificate(directory: Path, name: str) -> tuple[Path, Path]:
    from asyncua.crypto.cert_gen import setup_self_signed_certificate

    cert, key = directory / f"{name}.der", directory / f"{name}_key.pem"
    asyncio.run(
        setup_self_signed_certificate(
            key,
            cert,
            CLIENT_URI,
            "localhost",
            [ExtendedKeyUsageOID.CLIENT_AUTH],
            {"commonName": name},
        )
    )
    return cert, key


@pytest.fixture(scope="module")
def secured(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[tuple[str, tuple[Path, Path], tuple[Path, Path]]]:
    """(endpoint, trusted client cert+key, untrusted client cert+key)."""
    tmp = tmp_path_factory.mktemp("opcua-secure")
    certs = tmp / "certs"
    (certs / "trusted").mkdir(parents=True)
    trusted = _certificate(tmp, "trusted-plc")
    untrusted = _certificate(tmp, "stranger")
    (certs / "trusted" / "trusted-plc.der").write_bytes(trusted[0].read_bytes())
    settings = make_settings(
        tmp, opcua_port=0, opcua_security="sign_and_encrypt", opcua_cert_dir=certs
    )
    with TestClient(create_app(settings)) as tc:
        url = tc.get("/api/v1/ready", headers=H).json()["detail"]["opcua_url"]
        yield url, trusted, untrusted


def _distribute(url: str, cert: tuple[Path, Path] | None) -> bool:
    async def main() -> bool:
        client = Client(url, timeout=10)
        client.application_uri = CLIENT_URI
        if cert is not None:
            await client.set_security_string(f"Basic256Sha256,SignAndEncrypt,{cert[0]},{cert[1]}")
        client.set_user("cdpr-token")
        client.set_password(TOKEN)
        async with client:
            ns = await client.get_namespace_index(NAMESPACE_URI)
            rowc = client.get_node(ua.NodeId("Robots/rowc", ns))
            out = await rowc.call_method(
                ua.NodeId("Robots/rowc/Distribute", ns),
                ua.Variant([], ua.VariantType.Double, is_array=True),
                ua.Variant([], ua.VariantType.Double, is_array=True),
                "",
                0.0,
            )
            return len(out[0]) == 8

    return asyncio.run(main())


def test_the_endpoints_offer_sign_and_encrypt_only(
    secured: tuple[str, tuple[Path, Path], tuple[Path, Path]],
) -> None:
    url = secured[0]

    async def endpoints() -> set[tuple[str, str]]:
        client = Client(url, timeout=10)
        return {
            (e.SecurityPolicyUri.rsplit("#", 1)[-1], e.SecurityMode.name)
            for e in await client.connect_and_get_server_endpoints()
        }

    assert asyncio.run(endpoints()) == {
        ("Basic256Sha256", "SignAndEncrypt"),
        ("Aes128_Sha256_RsaOaep", "SignAndEncrypt"),
    }


def test_a_trusted_client_is_served(
    secured: tuple[str, tuple[Path, Path], tuple[Path, Path]],
) -> None:
    assert _distribute(secured[0], secured[1])


def test_an_untrusted_client_is_refused(
    secured: tuple[str, tuple[Path, Path], tuple[Path, Path]],
) -> None:
    with pytest.raises(UaStatusCodeError) as info:
        _distribute(secured[0], secured[2])
    assert type(info.value).__name__ == "BadCertificateUntrusted"


def test_a_client_without_security_is_refused(
    secured: tuple[str, tuple[Path, Path], tuple[Path, Path]],
) -> None:
    with pytest.raises(ua.UaError, match="No matching endpoints"):  # None is not offered
        _distribute(secured[0], None)
