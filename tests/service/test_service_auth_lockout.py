"""The authentication throttle cannot be turned against a token's holder.

An attacker who knows a named token's public id floods wrong secrets for it, over REST and on
stream opens, from its own address; meanwhile the holder, from another address, gets in every
time, also when its token is not cached (every token-table change makes the server hash it
again). The flood is refused throughout, and once past the per-address limit the attacker's
address is refused without hashing, even with a valid token of its own."""

from __future__ import annotations

import json
import secrets
import socket
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from cdpr_devtools import LiveServer
from service.security.tokens import ADDRESS_FAIL_MAX
from tests.service.conftest import ROWC_POSE, TOKEN

HOLDER_ADDRESS = "127.0.0.1"
ATTACKER_ADDRESS = "127.0.0.2"  # another loopback address: another client as far as the server


def _client(url: str, address: str, token: str) -> httpx.Client:
    return httpx.Client(
        base_url=url + "/api/v1",
        timeout=30,
        headers={"Authorization": f"Bearer {token}"},
        transport=httpx.HTTPTransport(local_address=address),
    )


def _stream(url: str, address: str, token: str) -> tuple[int | None, dict[str, object] | None]:
    """(close code or None, first reply or None) of a stream opened from ``address``."""
    u = urlsplit(url)
    sock = socket.create_connection((u.hostname, u.port), timeout=30, source_address=(address, 0))
    ws_url = f"ws://{u.hostname}:{u.port}/api/v1/robots/rowc/stream"
    with connect(
        ws_url, sock=sock, additional_headers={"Authorization": f"Bearer {token}"}, open_timeout=30
    ) as ws:
        try:
            ws.send(json.dumps({"seq": 1, "pose": ROWC_POSE}))
            reply = json.loads(ws.recv(timeout=30))
        except ConnectionClosed as exc:
            return (exc.rcvd.code if exc.rcvd else None), None
        return None, reply


@pytest.mark.slow  # long tier (scripts/test.sh)
def test_a_flood_of_wrong_secrets_never_locks_the_holder_out(tmp_path: Path) -> None:
    try:
        socket.create_connection(
            ("127.0.0.1", 9), source_address=(ATTACKER_ADDRESS, 0), timeout=1
        ).close()
    except ConnectionRefusedError:
        pass
    except OSError:
        pytest.skip("no second loopback address on this host")
    with LiveServer(tmp_path / "cdpr.sqlite3", token=TOKEN) as srv:
        admin = _client(srv.url, HOLDER_ADDRESS, TOKEN)
        made = admin.post("/tokens", json={"name": "holder", "scopes": ["operate"]}).json()
        other = admin.post("/tokens", json={"name": "other", "scopes": ["operate"]}).json()
        holder_token, token_id = made["token"], made["id"]
        flood = _client(srv.url, ATTACKER_ADDRESS, "placeholder")
        refused = 0
        for i in range(3 * ADDRESS_FAIL_MAX):
            guess = f"cdprtk_{token_id}.{secrets.token_urlsafe(32)}"
            r = flood.get("/robots/rowc", headers={"Authorization": f"Bearer {guess}"})
            assert r.status_code == 401
            refused += 1
            if i % 3 == 0:
                code, reply = _stream(srv.url, ATTACKER_ADDRESS, guess)
                assert reply is None
                assert code == 1008
            # the holder, right after each wrong guess, with its token uncached
            admin.post("/tokens", json={"name": f"churn-{i}", "scopes": ["read"]})
            mine = _client(srv.url, HOLDER_ADDRESS, holder_token)
            assert mine.get("/robots/rowc").status_code == 200, f"holder refused at guess {i}"
            mine.close()
            if i % 5 == 0:
                code, reply = _stream(srv.url, HOLDER_ADDRESS, holder_token)
                assert code is None
                assert reply is not None
                assert reply["seq"] == 1
        assert refused == 3 * ADDRESS_FAIL_MAX
        # past the limit the attacker's address is refused without hashing, whatever it sends
        assert (
            flood.get(
                "/robots/rowc", headers={"Authorization": f"Bearer {other['token']}"}
            ).status_code
            == 401
        )
        # ... while that token works from anywhere else
        assert (
            _client(srv.url, HOLDER_ADDRESS, other["token"]).get("/robots/rowc").status_code == 200
        )
        flood.close()
        admin.close()
