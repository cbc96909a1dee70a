"""The geometric model defaults to the robot's own on REST (II for ROMP, whose definition has
swivel pulleys; I for ROWC) and every answer names the one that computed it."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

API = "/api/v1/robots"


@pytest.mark.parametrize(("robot", "own"), [("romp", "II"), ("rowc", "I")])
def test_rest_defaults_to_the_robots_own_model(client: TestClient, robot: str, own: str) -> None:
    assert client.get(f"{API}/{robot}/model").json()["geometric_model"] == own
    for route in ("geometry", "wrench-matrix"):
        implicit = client.post(f"{API}/{robot}/{route}", json={}).json()
        explicit = client.post(f"{API}/{robot}/{route}", json={"model": own}).json()
        assert implicit["model"] == own
        assert implicit == explicit
    for route in ("distribute", "polygon", "stiffness"):
        implicit = client.post(f"{API}/{robot}/{route}", json={}).json()
        explicit = client.post(f"{API}/{robot}/{route}", json={"model": own}).json()
        assert implicit["geometric_model"] == own, route
        assert np.allclose(
            implicit["tensions"] if "tensions" in implicit else implicit["barycenter"]["tensions"],
            explicit["tensions"] if "tensions" in explicit else explicit["barycenter"]["tensions"],
            atol=1e-9,
        ), route


def test_romp_model_ii_differs_from_model_i(client: TestClient) -> None:
    """The default is not model I for ROMP: its pulleys change the cable lengths."""
    own = client.post(
        f"{API}/romp/cable-lengths", json={"poses": [[0, -0.12, 1.5175, 0, 0, 0]]}
    ).json()
    point = client.post(
        f"{API}/romp/cable-lengths", json={"poses": [[0, -0.12, 1.5175, 0, 0, 0]], "model": "I"}
    ).json()
    assert own["model"] == "II"
    assert point["model"] == "I"
    assert np.abs(np.array(own["lengths"]) - np.array(point["lengths"])).max() > 1e-3
