"""Calls that misuse the client's typed methods: mypy must flag every line marked ``# bad``
(tests/client/test_client_surface.py runs it). Not imported by the suite."""

from cdpr_client import AsyncClient, Client


def sync_calls(c: Client) -> None:
    c.distribute("rowc", pose=[1.5, 0.35, 0.59, 0, 0, 0], method="barycenter")  # ok
    c.distribute("rowc", methd="barycenter")  # bad
    c.distribute("rowc", method="fastest")  # bad
    c.distribute("rowc", nu="half")  # bad
    c.polygon("rowc", sotda="sotda_best")  # bad
    c.polygon("rowc", pose="home")  # bad
    c.solve(W=[[1.0, 1.0]], wrench=[0.0], t_min=1.0, t_max=2.0)  # ok
    c.solve(W=[[1.0, 1.0]], wrench=[0.0], t_min="low", t_max=2.0)  # bad
    c.emergency_stop("romp", pose=[0, 0, 1, 0, 0, 0], twist=[0.4, 0, 0, 0, 0, 0])  # ok
    c.estop("romp", strategy="fast")  # bad
    c.submit_workspace("romp", plot="yes")  # bad
    c.submit_workspace("romp", model="III")  # bad
    c.stream("rowc", encoding="xml")  # bad
    c.stream("rowc", method="sotda_corners", deadline="2ms")  # bad


async def async_calls(c: AsyncClient) -> None:
    await c.distribute("rowc", methd="barycenter")  # bad
    await c.polygon("rowc", nu=[0.5])  # bad
    await c.solve(W="identity")  # bad
    await c.emergency_stop("romp", window="long")  # bad
    await c.submit_workspace("romp", remove_cable="first")  # bad
    c.stream("rowc", model="II", encoding="yaml")  # bad
