"""The pages outside /api/v1: /docs and /redoc from local assets, / → console, /metrics."""

from __future__ import annotations

import re

from fastapi.testclient import TestClient

from service.build import git_sha
from service.routes.doc_pages import ASSETS


def test_docs_pages_reference_only_local_assets(client: TestClient) -> None:
    """Neither page names another host; every asset they name is served; the policy is
    same-origin and allows Swagger UI's inline script by its hash only."""
    for page in ("/docs", "/redoc"):
        r = client.get(page)
        assert r.status_code == 200, page
        assert "http://" not in r.text, page
        assert "https://" not in r.text, page
        csp = r.headers["content-security-policy"]
        assert "default-src 'self'" in csp
        assert "unsafe-eval" not in csp
        assert "script-src 'self'" in csp
        assert "'unsafe-inline'" not in csp.split(";")[1]
        for url in re.findall(r'(?:src|href)="([^"]+)"', r.text):
            assert url.startswith("/docs/assets/"), url
            asset = client.get(url)
            assert asset.status_code == 200, url
            assert len(asset.content) > 1000
    assert "'sha256-" in client.get("/docs").headers["content-security-policy"]
    assert set(ASSETS) >= {"swagger-ui-bundle.js", "swagger-ui.css", "redoc.standalone.js"}
    assert client.get("/docs/assets/app.py").status_code == 404
    assert client.get("/docs/assets/..%2Fcore.py").status_code == 404


def test_root_redirects_to_the_console(client: TestClient) -> None:
    r = client.get("/", follow_redirects=False)
    assert r.status_code == 307
    assert r.headers["location"] == "/ui/"


def test_metrics_at_the_root_with_build_info(client: TestClient, auth: dict[str, str]) -> None:
    """/metrics answers like /api/v1/metrics, under the same scope (anonymous callers get it
    under the default CDPR_ANONYMOUS=compute; the rule is the /api/v1 one), and carries
    ``cdpr_build_info{version, git_sha}``."""
    r = client.get("/metrics", headers=auth)
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/plain")
    line = next(x for x in r.text.splitlines() if x.startswith("cdpr_build_info{"))
    assert f'git_sha="{git_sha()}"' in line
    assert 'version="0.1.0"' in line
    assert line.endswith(" 1.0")
    assert "cdpr_build_info{" in client.get("/api/v1/metrics", headers=auth).text
    bad = client.get("/metrics", headers={"Authorization": "Bearer wrong"})
    assert bad.status_code == 401
