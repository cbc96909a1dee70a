"""The OPC UA server's life: its own thread and event loop, started and stopped by the app.

:class:`OpcUaPlane` runs an asyncua server on ``CDPR_HOST:CDPR_OPCUA_PORT`` in a thread of its
own with its own event loop, so OPC UA sessions, browsing and subscriptions never queue behind
HTTP requests on the app's loop (they share the process and its GIL: a dedicated process, like
the stream plane, is the step beyond). :meth:`OpcUaPlane.start` returns once the endpoint
listens (its port: :attr:`OpcUaPlane.port`); :meth:`OpcUaPlane.stop` closes every session and
the socket (the app's lifespan calls both: on SIGTERM uvicorn ends the lifespan).

Security (docs/opcua.md): a server certificate and key in ``CDPR_OPCUA_CERT_DIR`` (created on
first start when missing or expired, replaceable by the operator's own), the policies
Basic256Sha256 and Aes128_Sha256_RsaOaep in Sign and SignAndEncrypt modes, and the None policy
only when ``CDPR_OPCUA_SECURITY=none`` *and* the host is loopback. Client certificates are
checked against ``<cert dir>/trusted`` when it holds any. Users: service/opcua/access.py.

The address space (service/opcua/nodes.py; the cycle variables: service/opcua/cycle.py) is
built from the registry at start and refreshed every ``CDPR_OPCUA_REFRESH_S``: new robots
appear, deleted ones go, and a robot whose active model moved (a new version, a payload) gets
its variables rewritten, ModelTag last.
"""

from __future__ import annotations

import asyncio
import logging
import socket
import threading
from pathlib import Path
from typing import Any

from asyncua import Node, Server, ua
from asyncua.common.callback import CallbackType
from asyncua.crypto.cert_gen import setup_self_signed_certificate
from asyncua.crypto.truststore import TrustStore
from asyncua.crypto.validator import CertificateValidator, CertificateValidatorOptions
from cryptography.x509.oid import ExtendedKeyUsageOID

import service
from service.opcua.access import CallerRuleset, TokenUserManager
from service.opcua.cycle import CycleExchange
from service.opcua.methods import (
    DISTRIBUTE_IN,
    PAYLOAD_IN,
    PAYLOAD_OUT,
    STOP_IN,
    VALIDATE_IN,
    Counters,
    RobotMethods,
    distribute_out,
    stop_out,
    validate_out,
)
from service.opcua.nodes import (
    RobotNodes,
    Types,
    add_robot,
    add_types,
    add_value,
    nid,
    update_robot,
)
from service.security.auth import security_of
from service.settings import Settings, is_loopback
from service.state import AppState

log = logging.getLogger("cdpr.opcua")

APPLICATION_URI = "urn:cdpr-service:server"
ENDPOINT_PATH = "/cdpr"
START_TIMEOUT_S = 120.0  # the standard address space alone takes seconds on a loaded host

_POLICIES = {
    "sign": [
        ua.SecurityPolicyType.Basic256Sha256_Sign,
        ua.SecurityPolicyType.Aes128Sha256RsaOaep_Sign,
    ],
    "sign_and_encrypt": [
        ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt,
        ua.SecurityPolicyType.Aes128Sha256RsaOaep_SignAndEncrypt,
    ],
}


def security_policies(settings: Settings) -> list[ua.SecurityPolicyType]:
    """The policies the endpoint offers (module doc): None only on loopback."""
    chosen = list(_POLICIES["sign_and_encrypt"])
    if settings.opcua_security in ("none", "sign"):
        chosen += _POLICIES["sign"]
    if settings.opcua_security == "none" and is_loopback(settings.host):
        chosen.append(ua.SecurityPolicyType.NoSecurity)
    return chosen


def cert_dir(settings: Settings) -> Path:
    return settings.opcua_cert_dir or settings.db_path.parent / "opcua"


def _free_port(host: str) -> int:
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.bind((host, 0))
        port: int = s.getsockname()[1]
        return port


class OpcUaPlane:
    """The OPC UA server of one app (module doc)."""

    def __init__(self, state: AppState) -> None:
        self.state = state
        self.settings = state.settings
        self.port: int | None = None
        self.url: str | None = None
        self.counters = Counters()
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._started = threading.Event()
        self._error: BaseException | None = None
        self._robots: dict[str, RobotNodes] = {}

    # -- thread side ----------------------------------------------------------------------------
    def start(self) -> int:
        """Start the server thread; return the port once it listens (blocking).

        Raises:
            RuntimeError: the server could not start (the reason is chained)."""
        self._thread = threading.Thread(target=self._run, name="cdpr-opcua", daemon=True)
        self._thread.start()
        if not self._started.wait(START_TIMEOUT_S):
            raise RuntimeError("the OPC UA server did not start in time")
        if self._error is not None:
            raise RuntimeError(f"the OPC UA server could not start: {self._error}") from self._error
        assert self.port is not None
        return self.port

    def stop(self, timeout: float = 10.0) -> None:
        """Close every session and the endpoint; wait for the thread (blocking)."""
        loop, stop = self._loop, self._stop
        if loop is not None and stop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(stop.set)
        if self._thread is not None:
            self._thread.join(timeout)

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:  # reported to start(), or logged after it returned
            if not self._started.is_set():
                self._error = exc
                self._started.set()
            else:
                log.exception("the OPC UA server stopped on an error")

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        server = await self._server()
        await server.start()
        log.info(
            "OPC UA server listening",
            extra={"url": self.url, "policies": [p.name for p in security_policies(self.settings)]},
        )
        self._started.set()
        refresher = asyncio.create_task(self._refresh_loop(server))
        try:
            await self._stop.wait()
        finally:
            refresher.cancel()
            await server.stop()
            log.info("OPC UA server stopped")

    # -- the server ---------------------------------------------------------------------------
    async def _server(self) -> Server:
        settings = self.settings
        logging.getLogger("asyncua").setLevel(logging.ERROR)  # its INFO/WARNING: per request
        sec = security_of(self.state)
        server = Server(user_manager=TokenUserManager(sec))
        await server.init()
        host = settings.host
        self.port = settings.opcua_port or _free_port(host)
        bracketed = f"[{host}]" if ":" in host else host
        self.url = f"opc.tcp://{bracketed}:{self.port}{ENDPOINT_PATH}"
        server.set_endpoint(self.url)
        server.set_server_name("CDPR service")
        await server.set_application_uri(APPLICATION_URI)
        server.product_uri = "urn:cdpr-service"
        await self._certificates(server)
        server.set_security_policy(
            security_policies(settings), permission_ruleset=CallerRuleset(sec)
        )
        server.set_identity_tokens([ua.AnonymousIdentityToken, ua.UserNameIdentityToken])
        types = await add_types(server)
        await self._build(server, types)
        return server

    async def _certificates(self, server: Server) -> None:
        directory = cert_dir(self.settings)
        (directory / "trusted").mkdir(parents=True, exist_ok=True)
        key, cert = directory / "server_key.pem", directory / "server_cert.der"
        await setup_self_signed_certificate(
            key,
            cert,
            APPLICATION_URI,
            socket.gethostname(),
            [ExtendedKeyUsageOID.SERVER_AUTH],
            {
                "countryName": "XX",
                "organizationName": "CDPR service",
                "commonName": "CDPR service OPC UA",
            },
        )
        key.chmod(0o600)
        await server.load_certificate(str(cert))
        await server.load_private_key(str(key))
        trusted = [
            p for p in (directory / "trusted").iterdir() if p.suffix.lower() in (".der", ".pem")
        ]
        if trusted:
            store = TrustStore([directory / "trusted"], [])
            await store.load()
            opts = CertificateValidatorOptions  # validity period, application URI, the list
            server.set_certificate_validator(
                CertificateValidator(
                    opts.BASIC_VALIDATION | opts.TRUSTED | opts.REVOKED | opts.PEER_CLIENT, store
                ).validate
            )
        else:
            log.warning(
                "no trusted OPC UA client certificates: any client certificate is "
                "accepted on the signed policies (users still need a token)",
                extra={"trusted_dir": str(directory / "trusted")},
            )

    async def _build(self, server: Server, types: Types) -> None:
        ns = types.ns
        self.types = types
        self.sec = security_of(self.state)
        self.methods = RobotMethods(self.state, self.sec, self.counters)
        self.cycle = CycleExchange(self.methods, types, self.sec, self.counters)
        server.subscribe_server_callback(CallbackType.PostWrite, self.cycle.on_write)
        root = await server.nodes.objects.add_object(nid(ns, "CDPR"), ua.QualifiedName("CDPR", ns))
        svc = await root.add_object(nid(ns, "Service"), ua.QualifiedName("Service", ns))
        self._service: dict[str, Node] = {}
        for name, value, vtype in (
            ("Version", service.__version__, ua.VariantType.String),
            ("Ready", False, ua.VariantType.Boolean),
            ("Robots", 0, ua.VariantType.UInt32),
            ("MethodCalls", 0, ua.VariantType.UInt64),
            ("MethodFailures", 0, ua.VariantType.UInt64),
            ("MethodsRefused", 0, ua.VariantType.UInt64),
        ):
            self._service[name] = await add_value(svc, ns, f"Service/{name}", name, value, vtype)
        self._folder = await root.add_folder(nid(ns, "Robots"), ua.QualifiedName("Robots", ns))
        await self.refresh(server)

    async def _add_robot(self, server: Server, model: Any) -> RobotNodes:
        ns, rid = self.types.ns, model.record.id
        nodes = await add_robot(server, self._folder, ns, model)
        base = f"Robots/{rid}"
        await nodes.obj.add_method(
            nid(ns, f"{base}/Distribute"),
            ua.QualifiedName("Distribute", ns),
            self.methods.distribute(rid),
            [a.argument() for a in DISTRIBUTE_IN],
            [a.argument() for a in distribute_out(self.types)],
        )
        await nodes.obj.add_method(
            nid(ns, f"{base}/PlanStop"),
            ua.QualifiedName("PlanStop", ns),
            self.methods.plan_stop(rid),
            [a.argument() for a in STOP_IN],
            [a.argument() for a in stop_out(self.types)],
        )
        await nodes.obj.add_method(
            nid(ns, f"{base}/ValidatePose"),
            ua.QualifiedName("ValidatePose", ns),
            self.methods.validate_pose(rid),
            [a.argument() for a in VALIDATE_IN],
            [a.argument() for a in validate_out(self.types)],
        )
        await nodes.obj.add_method(
            nid(ns, f"{base}/SetPayload"),
            ua.QualifiedName("SetPayload", ns),
            self.methods.set_payload(rid),
            [a.argument() for a in PAYLOAD_IN],
            [a.argument() for a in PAYLOAD_OUT],
        )
        await self.cycle.add(nodes.obj, rid)
        return nodes

    async def refresh(self, server: Server) -> None:
        """Bring the robots' nodes and the Service variables up to date (module doc)."""
        state = self.state

        def read() -> dict[str, Any]:
            out = {}
            for rec in state.registry.list():
                try:
                    out[rec.id] = state.models.active(rec.id)
                except Exception as exc:  # a robot deleted meanwhile, or no longer valid
                    log.debug("robot skipped", extra={"robot": rec.id, "error": str(exc)})
            return out

        models = await asyncio.to_thread(read)
        for rid in [r for r in self._robots if r not in models]:
            self.cycle.forget(rid)
            await server.delete_nodes([self._robots.pop(rid).obj], recursive=True)
        for rid, model in models.items():
            nodes = self._robots.get(rid)
            if nodes is None:
                self._robots[rid] = await self._add_robot(server, model)
            else:
                await update_robot(nodes, model)
        c = self.counters
        for name, value in (
            ("Ready", state.ready),
            ("Robots", len(self._robots)),
            ("MethodCalls", c.calls),
            ("MethodFailures", c.failures),
            ("MethodsRefused", c.refused),
        ):
            vtype = (
                ua.VariantType.Boolean
                if name == "Ready"
                else (ua.VariantType.UInt32 if name == "Robots" else ua.VariantType.UInt64)
            )
            await self._service[name].write_value(ua.Variant(value, vtype))

    async def _refresh_loop(self, server: Server) -> None:
        while True:
            await asyncio.sleep(self.settings.opcua_refresh_s)
            try:
                await self.refresh(server)
            except Exception:  # never fatal: the next period tries again
                log.exception("OPC UA address space refresh failed")


__all__ = ["APPLICATION_URI", "ENDPOINT_PATH", "OpcUaPlane", "cert_dir", "security_policies"]
