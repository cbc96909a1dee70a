"""The OPC UA endpoint with a real asyncua client over TCP on 127.0.0.1 (an ephemeral port):
browse, read, Distribute (feasible, infeasible, bad input), SetPayload and its scope, the
sessions' credentials, the audit trail, and a failing call that leaves the server serving."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pytest
from asyncua import Client, ua
from asyncua.ua.uaerrors import UaStatusCodeError
from fastapi.testclient import TestClient

from service.app import create_app
from service.opcua.nodes import NAMESPACE_URI, unit_id
from solvers.tension.result import Status
from tests.service.conftest import ROWC_POSE, TOKEN, make_settings
from tests.testlib import wait_until

T = TypeVar("T")
CLIENT_URI = "urn:cdpr-tests:opcua-client"
HOME: list[float] = []  # an empty array: the robot's home pose
NONE: list[float] = []


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    """The service with OPC UA on (any free port), a configured token, anonymous refused."""
    tmp = tmp_path_factory.mktemp("opcua")
    settings = make_settings(tmp, opcua_port=0, anonymous="none", opcua_refresh_s=0.2)
    with TestClient(create_app(settings)) as tc:
        yield tc


@pytest.fixture(scope="module")
def url(app: TestClient) -> str:
    value = app.get("/api/v1/ready", headers=H).json()["detail"]["opcua_url"]
    assert value.startswith("opc.tcp://127.0.0.1:")
    return str(value)


@pytest.fixture(scope="module")
def operator(app: TestClient) -> tuple[str, str]:
    """(user name, token) of a named token with the operate scope only."""
    r = app.post("/api/v1/tokens", json={"name": "plc-operate", "scopes": ["operate"]}, headers=H)
    assert r.status_code == 201, r.text
    return "plc-operate", r.json()["token"]


ADMIN = ("cdpr-token", TOKEN)
H = {"Authorization": f"Bearer {TOKEN}"}  # REST (anonymous callers are refused here)


def session(
    url: str,
    user: tuple[str, str] | None,
    fn: Callable[[Client, int], Awaitable[T]],
    security: str | None = None,
) -> T:
    """Run ``fn(client, namespace index)`` in one OPC UA session as ``user`` (``security``:
    asyncua's ``Policy,Mode,certificate,key``; default the None policy)."""

    async def main() -> T:
        client = Client(url, timeout=30)
        if security is not None:
            client.application_uri = CLIENT_URI
            await client.set_security_string(security)
        if user is not None:
            client.set_user(user[0])
            client.set_password(user[1])
        async with client:
            ns = await client.get_namespace_index(NAMESPACE_URI)
            return await fn(client, ns)

    return asyncio.run(main())


def variant(values: list[float]) -> ua.Variant:
    return ua.Variant(values, ua.VariantType.Double, is_array=True)


def distribute_args(
    pose: list[float], wrench: list[float], method: str = "", nu: float = 0.0
) -> list[ua.Variant]:
    return [
        variant(pose),
        variant(wrench),
        ua.Variant(method, ua.VariantType.String),
        ua.Variant(nu, ua.VariantType.Double),
    ]


async def call_raw(
    c: Client, ns: int, robot: str, method: str, args: list[ua.Variant]
) -> ua.CallMethodResult:
    """The full CallMethodResult (status, per-argument results and diagnostics)."""
    req = ua.CallMethodRequest(
        ObjectId=ua.NodeId(f"Robots/{robot}", ns),
        MethodId=ua.NodeId(f"Robots/{robot}/{method}", ns),
        InputArguments=args,
    )
    results = await c.uaclient.call([req])
    return results[0]


async def enum_strings(c: Client, ns: int, name: str) -> list[str]:
    node = c.get_node(ua.NodeId(f"Types/{name}/EnumStrings", ns))
    return [t.Text for t in await node.read_value()]


# -- browse and read ------------------------------------------------------------------------------
def test_browse_robots_and_read_the_active_model(
    app: TestClient, url: str, operator: tuple[str, str]
) -> None:
    rest = app.get("/api/v1/robots/rowc", headers=H).json()["definition"]
    model = app.get("/api/v1/robots/rowc/model", headers=H).json()

    async def browse(c: Client, ns: int) -> dict[str, Any]:
        root = await c.nodes.objects.get_child([f"{ns}:CDPR"])
        robots = await root.get_child([f"{ns}:Robots"])
        names = [(await n.read_browse_name()).Name for n in await robots.get_children()]
        rowc = await robots.get_child([f"{ns}:rowc"])
        members = [(await n.read_browse_name()).Name for n in await rowc.get_children()]
        am = await rowc.get_child([f"{ns}:ActiveModel"])
        values = {
            (await n.read_browse_name()).Name: await n.read_value() for n in await am.get_children()
        }
        tmin = await am.get_child([f"{ns}:TMin"])
        eu = await (await tmin.get_child(["0:EngineeringUnits"])).read_value()
        mass_eu = await (
            await (await am.get_child([f"{ns}:Mass"])).get_child(["0:EngineeringUnits"])
        ).read_value()
        typedef = await tmin.read_type_definition()
        return {
            "names": names,
            "members": members,
            "values": values,
            "eu": eu,
            "mass_eu": mass_eu,
            "typedef": typedef,
        }

    got = session(url, operator, browse)
    assert {"rowc", "romp", "camera4", "planar4"} <= set(got["names"])
    assert {"ActiveModel", "Distribute", "SetPayload"} <= set(got["members"])
    v = got["values"]
    cables = rest["cables"]
    assert v["Cables"] == len(cables)
    limits = rest["tension_limits"]  # the definition's: one value for every cable, or a list
    for name, key in (("TMin", "min"), ("TMax", "max")):
        want = limits[key] if isinstance(limits[key], list) else [limits[key]] * len(cables)
        assert v[name] == pytest.approx(want)
    assert v["ModelTag"] == model["tag"]
    assert v["Mass"] == pytest.approx(model["total_mass"])
    assert v["GeometricModel"] == model["geometric_model"]
    assert v["Redundancy"] == len(cables) - 6
    # IEC 62541-8 units: the UNECE codes' published UnitIds (newton NEW, kilogram KGM)
    assert got["eu"].UnitId == 5129559 == unit_id("NEW")
    assert got["eu"].DisplayName.Text == "N"
    assert got["mass_eu"].UnitId == 4933453 == unit_id("KGM")
    assert got["typedef"] == ua.NodeId(ua.ObjectIds.AnalogItemType)


def test_status_enumeration_is_a_datatype_with_every_status(
    url: str, operator: tuple[str, str]
) -> None:
    async def read(c: Client, ns: int) -> tuple[list[str], list[str]]:
        return await enum_strings(c, ns, "TensionStatus"), await enum_strings(c, ns, "SafetyAction")

    statuses, actions = session(url, operator, read)
    assert statuses == [s.value for s in Status]
    assert actions == ["none", "emergency_stop"]


# -- Distribute -----------------------------------------------------------------------------------
def test_distribute_equals_rest_and_balances_the_wrench(
    app: TestClient, url: str, operator: tuple[str, str]
) -> None:
    wrench = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
    rest = app.post(
        "/api/v1/robots/rowc/distribute",
        json={"pose": ROWC_POSE, "external_wrench": wrench, "method": "closed_form"},
        headers=H,
    ).json()

    async def call(c: Client, ns: int) -> Any:
        rowc = c.get_node(ua.NodeId("Robots/rowc", ns))
        out = await rowc.call_method(
            ua.NodeId("Robots/rowc/Distribute", ns),
            *distribute_args(ROWC_POSE, wrench, "closed_form"),
        )
        return out, await enum_strings(c, ns, "TensionStatus")

    (tensions, diagnostic, status, action, message, tag), names = session(url, operator, call)
    assert names[status] == rest["status"] == "feasible"
    assert action == 0  # none
    assert diagnostic == []
    assert tensions == pytest.approx(rest["tensions"], rel=1e-12, abs=1e-9)
    assert tag == app.get("/api/v1/robots/rowc/model", headers=H).json()["tag"]
    # independent of both answers' code path: W t = −w with REST's wrench matrix
    W = np.asarray(
        app.post("/api/v1/robots/rowc/wrench-matrix", json={"pose": ROWC_POSE}, headers=H).json()[
            "matrix"
        ]
    )
    t = np.asarray(tensions)
    assert np.abs(W @ t + np.asarray(rest["wrench"])).max() < 1e-6 * (1 + np.abs(t).max())
    assert np.all(t >= 10.0 - 1e-9)


def test_infeasible_is_a_status_with_emergency_stop_and_no_tensions(
    url: str, operator: tuple[str, str]
) -> None:
    async def call(c: Client, ns: int) -> Any:
        res = await call_raw(
            c,
            ns,
            "rowc",
            "Distribute",
            distribute_args(ROWC_POSE, [0.0, 5000.0, 0.0, 0.0, 0.0, 0.0]),
        )
        return (
            res,
            await enum_strings(c, ns, "TensionStatus"),
            await enum_strings(c, ns, "SafetyAction"),
        )

    res, statuses, actions = session(url, operator, call)
    assert res.StatusCode.is_good()  # physics is an answer, not an error
    tensions, diagnostic, status, action, message, _ = [v.Value for v in res.OutputArguments]
    assert statuses[status] == "infeasible"
    assert actions[action] == "emergency_stop"
    assert tensions == []  # the reply rule: nothing to apply
    assert len(diagnostic) == 8  # the candidate, as REST's diagnostic_tensions
    assert message


@pytest.mark.parametrize(
    ("args", "code", "argument", "words"),
    [
        (distribute_args([1.5, 0.35], NONE), "BadInvalidArgument", 0, "Pose"),
        (distribute_args(ROWC_POSE, [1.0, 2.0, 3.0]), "BadInvalidArgument", 1, "ExternalWrench"),
        (distribute_args(ROWC_POSE, NONE, "no_such_method"), "BadInvalidArgument", 2, "Method"),
        (distribute_args(ROWC_POSE, NONE, "", 1.5), "BadInvalidArgument", 3, "Nu"),
        (
            [ua.Variant("1.5, 0.35", ua.VariantType.String)] + distribute_args(HOME, NONE)[1:],
            "BadTypeMismatch",
            0,
            "Pose",
        ),
        (distribute_args(ROWC_POSE, NONE)[:2], "BadArgumentsMissing", -1, "expected 4"),
    ],
)
def test_bad_input_is_a_bad_status_naming_the_argument(
    url: str,
    operator: tuple[str, str],
    args: list[ua.Variant],
    code: str,
    argument: int,
    words: str,
) -> None:
    async def call(c: Client, ns: int) -> tuple[ua.CallMethodResult, ua.CallMethodResult]:
        bad = await call_raw(c, ns, "rowc", "Distribute", args)
        good = await call_raw(c, ns, "rowc", "Distribute", distribute_args(HOME, NONE))
        return bad, good

    bad, good = session(url, operator, call)
    assert bad.StatusCode.name == code
    texts = [d.AdditionalInfo for d in bad.InputArgumentDiagnosticInfos if d.AdditionalInfo]
    assert texts
    assert words in texts[0]
    if argument >= 0:
        assert bad.InputArgumentResults[argument].name == code
        assert [r.is_good() for i, r in enumerate(bad.InputArgumentResults) if i != argument] == [
            True
        ] * (len(args) - 1)
    assert good.StatusCode.is_good()  # the same session goes on


def test_unknown_robot_method_node_is_bad(url: str, operator: tuple[str, str]) -> None:
    async def call(c: Client, ns: int) -> ua.CallMethodResult:
        return await call_raw(c, ns, "no-such-robot", "Distribute", distribute_args(HOME, NONE))

    assert session(url, operator, call).StatusCode.is_bad()


def test_a_failing_call_leaves_the_server_serving(
    url: str, operator: tuple[str, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import service.opcua.methods as methods

    def broken(*args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("a bug")

    monkeypatch.setattr(methods, "_distribute", broken)  # the REST route function it calls

    async def failing(c: Client, ns: int) -> ua.CallMethodResult:
        return await call_raw(c, ns, "rowc", "Distribute", distribute_args(HOME, NONE))

    res = session(url, operator, failing)
    assert res.StatusCode.name == "BadInternalError"
    assert "internal error" in res.InputArgumentDiagnosticInfos[0].AdditionalInfo
    monkeypatch.undo()

    async def fine(c: Client, ns: int) -> ua.CallMethodResult:  # a new session, a good call
        return await call_raw(c, ns, "rowc", "Distribute", distribute_args(HOME, NONE))

    assert session(url, operator, fine).StatusCode.is_good()


# -- credentials, scopes, audit -----------------------------------------------------------------
def _refused(url: str, user: tuple[str, str] | None) -> str:
    async def noop(c: Client, ns: int) -> None:
        return None

    with pytest.raises(UaStatusCodeError) as info:
        session(url, user, noop)
    return type(info.value).__name__


def test_sessions_without_or_with_wrong_credentials_are_refused(
    url: str, operator: tuple[str, str]
) -> None:
    assert _refused(url, None) == "BadUserAccessDenied"  # CDPR_ANONYMOUS=none
    assert (
        _refused(url, ("plc-operate", "cdprtk_0123456789ab.wrong-secret-wrong-secret"))
        == "BadUserAccessDenied"
    )
    assert _refused(url, ("someone-else", operator[1])) == "BadUserAccessDenied"
    assert _refused(url, ("cdpr-token", TOKEN + "x")) == "BadUserAccessDenied"


def test_operate_scope_cannot_set_payloads_configure_can(
    app: TestClient, url: str, operator: tuple[str, str]
) -> None:
    args = [
        ua.Variant(2.0, ua.VariantType.Double),
        variant([0.0, 0.0, 0.0]),
        ua.Variant("tool change", ua.VariantType.String),
    ]

    async def set_payload(c: Client, ns: int) -> ua.CallMethodResult:
        return await call_raw(c, ns, "rowc", "SetPayload", args)

    before = app.get("/api/v1/robots/rowc/model", headers=H).json()
    refused = session(url, operator, set_payload)
    assert refused.StatusCode.name == "BadUserAccessDenied"
    assert "configure" in refused.InputArgumentDiagnosticInfos[0].AdditionalInfo
    assert app.get("/api/v1/robots/rowc/model", headers=H).json()["tag"] == before["tag"]

    done = session(url, ADMIN, set_payload)
    assert done.StatusCode.is_good()
    version, tag = [v.Value for v in done.OutputArguments]
    after = app.get("/api/v1/robots/rowc/model", headers=H).json()
    assert (
        (version, tag)
        == (after["payload_version"], after["tag"])
        != (before["payload_version"], before["tag"])
    )
    assert after["total_mass"] == pytest.approx(before["total_mass"] + 2.0)

    async def model_of(c: Client, ns: int) -> tuple[str, float]:
        am = "Robots/rowc/ActiveModel/"
        return (
            await c.get_node(ua.NodeId(am + "ModelTag", ns)).read_value(),
            await c.get_node(ua.NodeId(am + "Mass", ns)).read_value(),
        )

    seen = wait_until(
        lambda: (m := session(url, operator, model_of))[0] == tag and m,
        "the new model tag in the address space",
    )
    assert seen[1] == pytest.approx(after["total_mass"])


def test_every_call_is_audited_with_the_caller(
    app: TestClient, url: str, operator: tuple[str, str]
) -> None:
    async def call(c: Client, ns: int) -> ua.CallMethodResult:
        return await call_raw(c, ns, "rowc", "Distribute", distribute_args([1.0], NONE))

    session(url, operator, call)
    r = app.get("/api/v1/audit", params={"actor": "plc-operate", "action": "opcua.call"}, headers=H)
    assert r.status_code == 200, r.text
    entries = r.json()["entries"]
    assert entries, "no audit entry for the OPC UA calls"
    newest = entries[0]
    assert newest["action"] == "opcua.call Distribute"
    assert newest["robot_id"] == "rowc"
    assert newest["status"] == 422
    assert newest["detail"]["opcua_status"] == "BadInvalidArgument"
    assert any(e["status"] == 200 for e in entries)


def test_cert_and_key_are_created_on_first_start(app: TestClient) -> None:
    from service.opcua.plane import cert_dir

    directory = Path(cert_dir(app.app.state.cdpr.settings))  # type: ignore[attr-defined]
    assert (directory / "server_cert.der").stat().st_size > 0
    assert (directory / "server_key.pem").stat().st_mode & 0o077 == 0


@pytest.fixture(scope="module")
def client_cert(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A self-signed client application certificate (DER) and its key (PEM)."""
    from asyncua.crypto.cert_gen import setup_self_signed_certificate
    from cryptography.x509.oid import ExtendedKeyUsageOID

    tmp = tmp_path_factory.mktemp("client-cert")
    cert, key = tmp / "client_cert.der", tmp / "client_key.pem"
    asyncio.run(
        setup_self_signed_certificate(
            key,
            cert,
            CLIENT_URI,
            "localhost",
            [ExtendedKeyUsageOID.CLIENT_AUTH],
            {"commonName": "cdpr tests"},
        )
    )
    return cert, key


@pytest.mark.parametrize(
    "policy",
    [
        "Basic256Sha256,SignAndEncrypt",
        "Basic256Sha256,Sign",
        "Aes128Sha256RsaOaep,SignAndEncrypt",
        "Aes128Sha256RsaOaep,Sign",
    ],
)
def test_signed_and_encrypted_policies_serve_the_same_methods(
    url: str, operator: tuple[str, str], client_cert: tuple[Path, Path], policy: str
) -> None:
    cert, key = client_cert

    async def call(c: Client, ns: int) -> tuple[ua.CallMethodResult, str]:
        res = await call_raw(c, ns, "rowc", "Distribute", distribute_args(HOME, NONE))
        return res, c.security_policy.URI

    res, uri = session(url, operator, call, security=f"{policy},{cert},{key}")
    assert res.StatusCode.is_good()
    assert uri.endswith(
        "#" + policy.split(",")[0].replace("Aes128Sha256RsaOaep", "Aes128_Sha256_RsaOaep")
    )


def test_the_none_policy_is_offered_on_loopback_only(tmp_path: Path) -> None:
    from service.opcua.plane import security_policies

    none = ua.SecurityPolicyType.NoSecurity
    loopback = make_settings(tmp_path, opcua_security="none")
    public = make_settings(tmp_path, opcua_security="none", host="0.0.0.0")
    encrypted = make_settings(tmp_path, opcua_security="sign_and_encrypt")
    assert none in security_policies(loopback)
    assert none not in security_policies(public)
    assert len(security_policies(public)) == 4  # both policies, Sign and SignAndEncrypt
    assert {p.name for p in security_policies(encrypted)} == {
        "Basic256Sha256_SignAndEncrypt",
        "Aes128Sha256RsaOaep_SignAndEncrypt",
    }


def test_a_revoked_token_ends_its_open_sessions(app: TestClient, url: str) -> None:
    r = app.post("/api/v1/tokens", json={"name": "plc-revoked", "scopes": ["operate"]}, headers=H)
    assert r.status_code == 201, r.text
    user = ("plc-revoked", r.json()["token"])

    async def call_revoke_call(c: Client, ns: int) -> tuple[bool, str]:
        first = await call_raw(c, ns, "rowc", "Distribute", distribute_args(HOME, NONE))
        gone = await asyncio.to_thread(app.delete, "/api/v1/tokens/plc-revoked", headers=H)
        assert gone.status_code == 200, gone.text
        with pytest.raises(UaStatusCodeError) as info:
            await call_raw(c, ns, "rowc", "Distribute", distribute_args(HOME, NONE))
        return first.StatusCode.is_good(), type(info.value).__name__

    assert session(url, user, call_revoke_call) == (True, "BadUserAccessDenied")
    assert _refused(url, user) == "BadUserAccessDenied"


def test_a_payload_change_reaches_the_subscribed_variables(
    app: TestClient, url: str, operator: tuple[str, str]
) -> None:
    """A payload set over REST: a subscriber to ROMP's ModelTag and Mass sees the new tag and
    the new total mass (within the refresh period: the wait is a hang detector)."""
    before = app.get("/api/v1/robots/romp/model", headers=H).json()

    async def watch(c: Client, ns: int) -> dict[str, list[Any]]:
        seen: dict[str, list[Any]] = {"ModelTag": [], "Mass": []}

        class Handler:
            def datachange_notification(self, node: Any, value: Any, data: Any) -> None:
                seen["ModelTag" if "ModelTag" in str(node.nodeid.Identifier) else "Mass"].append(
                    value
                )

        sub = await c.create_subscription(50, Handler())
        am = "Robots/romp/ActiveModel/"
        await sub.subscribe_data_change(
            [c.get_node(ua.NodeId(am + "ModelTag", ns)), c.get_node(ua.NodeId(am + "Mass", ns))]
        )
        r = await asyncio.to_thread(
            app.put,
            "/api/v1/robots/romp/payload",
            headers=H,
            json={"mass": 1.5, "reason": "gripper"},
        )
        assert r.status_code == 200, r.text
        after = (await asyncio.to_thread(app.get, "/api/v1/robots/romp/model", headers=H)).json()
        give_up = asyncio.get_running_loop().time() + 60.0  # a hang detector, not a deadline
        while after["tag"] not in seen["ModelTag"] and asyncio.get_running_loop().time() < give_up:
            await asyncio.sleep(0.05)
        await sub.delete()
        seen["after"] = [after]
        return seen

    seen = session(url, operator, watch)
    after = seen["after"][0]
    assert seen["ModelTag"][0] == before["tag"]  # the initial notification
    assert seen["ModelTag"][-1] == after["tag"] != before["tag"]
    assert seen["Mass"][-1] == pytest.approx(after["total_mass"])
    assert after["total_mass"] == pytest.approx(before["total_mass"] + 1.5)


# -- the cyclic exchange ------------------------------------------------------------------------
def _cycle_write(
    ns: int,
    robot: str,
    seq: int,
    pose: list[float] | None = None,
    wrench: list[float] | None = None,
) -> ua.WriteParameters:
    """One cycle's Write: the inputs given, then Input/Seq."""
    base = f"Robots/{robot}/Cycle/Input/"
    items = [
        (n, variant(v)) for n, v in (("Pose", pose), ("ExternalWrench", wrench)) if v is not None
    ]
    items.append(("Seq", ua.Variant(seq, ua.VariantType.UInt64)))
    return ua.WriteParameters(
        NodesToWrite=[
            ua.WriteValue(
                NodeId=ua.NodeId(base + name, ns),
                AttributeId=ua.AttributeIds.Value,
                Value=ua.DataValue(value),
            )
            for name, value in items
        ]
    )


async def _outputs(c: Client, ns: int, robot: str) -> dict[str, Any]:
    base = f"Robots/{robot}/Cycle/Output/"
    names = ("Tensions", "DiagnosticTensions", "Status", "Action", "Message", "Model", "Seq")
    return {n: await c.get_node(ua.NodeId(base + n, ns)).read_value() for n in names}


def test_a_cycle_write_updates_the_outputs_as_distribute_does(
    app: TestClient, url: str, operator: tuple[str, str]
) -> None:
    wrench = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
    rest = app.post(
        "/api/v1/robots/rowc/distribute",
        json={"pose": ROWC_POSE, "external_wrench": wrench},
        headers=H,
    ).json()

    async def cycle(
        c: Client, ns: int
    ) -> tuple[list[ua.StatusCode], dict[str, Any], list[ua.StatusCode], dict[str, Any]]:
        ok = await c.uaclient.write(_cycle_write(ns, "rowc", 7, ROWC_POSE, wrench))
        good = await _outputs(c, ns, "rowc")
        bad = await c.uaclient.write(_cycle_write(ns, "rowc", 8, [1.0, 2.0]))
        return ok, good, bad, await _outputs(c, ns, "rowc")

    ok, good, bad, stopped = session(url, operator, cycle)
    assert [r.is_good() for r in ok] == [True, True, True]
    assert good["Seq"] == 7
    assert good["Action"] == 0
    assert good["Tensions"] == pytest.approx(rest["tensions"], rel=1e-12, abs=1e-9)
    assert good["Status"] == [s.value for s in Status].index(rest["status"])
    assert bad[0].is_good()  # the Pose value is stored; the cycle it starts is refused
    assert bad[1].name == "BadInvalidArgument"
    assert stopped["Seq"] == 8
    assert stopped["Tensions"] == []
    assert stopped["Action"] == 1  # emergency_stop
    assert "Pose" in stopped["Message"]


def test_subscribed_outputs_deliver_every_cycle_in_order(
    url: str, operator: tuple[str, str]
) -> None:
    cycles = 40

    async def run(c: Client, ns: int) -> tuple[list[int], list[dict[str, Any]]]:
        seen: list[int] = []

        class Handler:
            def datachange_notification(self, node: Any, value: Any, data: Any) -> None:
                seen.append(int(value))

        sub = await c.create_subscription(10, Handler())
        await sub.subscribe_data_change(
            c.get_node(ua.NodeId("Robots/romp/Cycle/Output/Seq", ns)), queuesize=cycles + 10
        )
        results = []
        for k in range(1, cycles + 1):
            pose = [0.0, 0.0, 1.0 + 0.002 * k, 0.0, 0.0, 0.0]  # a slow climb
            await c.uaclient.write(_cycle_write(ns, "romp", 1000 + k, pose, NONE))
            results.append(await _outputs(c, ns, "romp"))
        give_up = asyncio.get_running_loop().time() + 60.0  # a hang detector
        while (
            not seen or seen[-1] != 1000 + cycles
        ) and asyncio.get_running_loop().time() < give_up:
            await asyncio.sleep(0.02)
        await sub.delete()
        return seen, results

    seen, results = session(url, operator, run)
    assert [r["Seq"] for r in results] == list(range(1001, 1001 + cycles))
    cycle_seqs = [s for s in seen if s > 1000]
    assert cycle_seqs == list(range(1001, 1001 + cycles))  # every cycle, in order


def test_only_cycle_inputs_are_writable_and_only_with_the_operate_scope(
    app: TestClient, url: str, operator: tuple[str, str]
) -> None:
    r = app.post("/api/v1/tokens", json={"name": "plc-read", "scopes": ["read"]}, headers=H)
    assert r.status_code == 201, r.text
    reader = ("plc-read", r.json()["token"])

    async def write_limits(c: Client, ns: int) -> list[ua.StatusCode]:
        return await c.uaclient.write(
            ua.WriteParameters(
                NodesToWrite=[
                    ua.WriteValue(
                        NodeId=ua.NodeId("Robots/rowc/ActiveModel/TMin", ns),
                        AttributeId=ua.AttributeIds.Value,
                        Value=ua.DataValue(variant([1.0] * 8)),
                    )
                ]
            )
        )

    assert session(url, operator, write_limits)[0].name == "BadUserAccessDenied"

    async def read_only_cycle(c: Client, ns: int) -> str:
        with pytest.raises(UaStatusCodeError) as info:
            await c.uaclient.write(_cycle_write(ns, "rowc", 99, ROWC_POSE))
        return type(info.value).__name__

    assert session(url, reader, read_only_cycle) == "BadUserAccessDenied"


# -- PlanStop -----------------------------------------------------------------------------------
def test_plan_stop_equals_rest_and_the_window_formula(
    app: TestClient, url: str, operator: tuple[str, str]
) -> None:
    home = app.get("/api/v1/robots/romp", headers=H).json()["home_pose"]
    twist = [0.4, 0.0, 0.0, 0.0, 0.0, 0.0]
    rest = app.post(
        "/api/v1/robots/romp/emergency-stop",
        headers=H,
        json={"state": {"pose": home, "twist": twist}, "strategy": "window", "window": 0.5},
    ).json()

    def args(strategy: str) -> list[ua.Variant]:
        return [
            variant(home),
            variant(twist),
            ua.Variant(strategy, ua.VariantType.String),
            ua.Variant(0.5, ua.VariantType.Double),
        ]

    async def call(
        c: Client, ns: int
    ) -> tuple[ua.CallMethodResult, ua.CallMethodResult, list[str]]:
        good = await call_raw(c, ns, "romp", "PlanStop", args("window"))
        bad = await call_raw(c, ns, "romp", "PlanStop", args("sideways"))
        return good, bad, await enum_strings(c, ns, "StopStatus")

    good, bad, statuses = session(url, operator, call)
    assert good.StatusCode.is_good()
    distance, stop_time, status, _ = [v.Value for v in good.OutputArguments]
    assert stop_time == pytest.approx(rest["stop_time"], abs=1e-12)
    assert distance == pytest.approx(rest["stop_distance"], abs=1e-12)
    assert statuses[status] == rest["status"]
    # a symmetric stop from v within T covers v T / 2 (jerk-limited: within 5 mm)
    assert stop_time == pytest.approx(0.5, abs=1e-6)
    assert distance == pytest.approx(0.4 * 0.5 / 2, abs=5e-3)
    assert bad.StatusCode.name == "BadInvalidArgument"
    assert bad.InputArgumentResults[2].name == "BadInvalidArgument"
    assert "Strategy" in bad.InputArgumentDiagnosticInfos[2].AdditionalInfo


# -- ValidatePose ------------------------------------------------------------------------------
def test_validate_pose_agrees_with_rest(
    app: TestClient, url: str, operator: tuple[str, str]
) -> None:
    """ValidatePose answers what /distribute (barycenter) and /clearance answer at the pose: the
    ROWC reference pose, and one outside the frame that does not hold (one session each)."""
    far = [ROWC_POSE[0] + 50.0, *ROWC_POSE[1:]]

    def validate(pose: list[float]) -> Any:
        async def call(c: Client, ns: int) -> Any:
            return await call_raw(
                c,
                ns,
                "rowc",
                "ValidatePose",
                [variant(pose), ua.Variant(0.0, ua.VariantType.Double)],
            )

        return session(url, operator, call)

    async def names_of(c: Client, ns: int) -> list[str]:
        return await enum_strings(c, ns, "TensionStatus")

    names = session(url, operator, names_of)
    answers = {}
    for p in (ROWC_POSE, far):
        res = validate(p)
        assert res.StatusCode.is_good(), res.StatusCode
        feasible, status, clear, worst, _message, _tag = (v.Value for v in res.OutputArguments)
        rest = app.post(
            "/api/v1/robots/rowc/distribute", json={"pose": p, "method": "barycenter"}, headers=H
        ).json()
        gap = app.post(
            "/api/v1/robots/rowc/clearance", json={"poses": [p], "detail": "worst"}, headers=H
        ).json()
        assert names[status] == rest["status"]
        assert feasible == (rest["feasible"] and rest["action"] == "none")
        assert clear == (not gap["interference"])
        assert worst == pytest.approx(gap["worst"], rel=1e-12)
        answers[tuple(p)] = feasible
    assert answers[tuple(far)] is False
    bad = validate([0.0, 0.0])
    assert bad.StatusCode.is_bad()
    assert bad.InputArgumentResults[0].is_bad()
