"""The import graph of the packages: no cycles, and the layers point one way (design §2).

Every ``import`` / ``from … import`` counts, also those inside functions (an in-function import
hides a cycle, it does not remove it); only imports under ``if TYPE_CHECKING:`` are left out
(they never run). Edges are between modules (``a.b.c``); ``from pkg import name`` counts as an
import of ``pkg.name`` when that is a module, else of ``pkg``.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = (
    "models",
    "solvers",
    "api_schemas",
    "service",
    "cdpr_client",
    "simulation",
    "cdpr_devtools",
)
#: layer -> the project packages it may import (design §2: service -> solvers -> models, …)
ALLOWED = {
    "models": {"models"},
    "solvers": {"solvers", "models"},
    "api_schemas": {"api_schemas"},
    "cdpr_client": {"cdpr_client", "api_schemas"},
    "simulation": {"simulation", "solvers", "models", "cdpr_client", "api_schemas"},
    "service": {
        "service",
        "solvers",
        "models",
        "api_schemas",
        "cdpr_client",
        "simulation",
        "cdpr_devtools",
    },
    # tools beside the product: they start the server as a subprocess and talk to it through the
    # client only (so the CLI's ``bench --local`` / ``soak`` and the tests use them without a
    # cycle)
    "cdpr_devtools": {"cdpr_devtools", "cdpr_client", "api_schemas"},
}
#: modules any layer may import: they import nothing of the project (checked below)
LEAVES = {"api_schemas", "api_schemas.limits", "api_schemas.errors"}
#: sub-package of service -> the sub-packages of service it may not import: the web plumbing
#: (security, jobs, stream) knows nothing of the routes or the command line, and the security
#: layer nothing of jobs or streams (only the app, the server and the CLI join them up)
SERVICE_FORBIDDEN = {
    "service.security": {"service.routes", "service.cli", "service.jobs", "service.stream"},
    "service.jobs": {"service.routes", "service.cli", "service.stream"},
    "service.stream": {"service.routes", "service.cli"},
    "service.routes": {"service.cli"},
}
#: the modules that assemble an application (routers, middleware, runners) are exempt
APP_ASSEMBLIES = {"service.app", "service.server", "service.stream.plane"}


def _modules() -> dict[str, Path]:
    mods: dict[str, Path] = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = path
    return mods


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _imports(module: str, path: Path, known: set[str]) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()

    def resolve(name: str) -> str | None:
        while name and name not in known:
            name = name.rpartition(".")[0]
        return name or None

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            for alias in node.names:
                if (target := resolve(alias.name)) is not None:
                    out.add(target)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".")
                anchor = anchor if is_pkg else anchor[:-1]
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            for alias in node.names:
                target = resolve(f"{base}.{alias.name}") or resolve(base)
                if target is not None:
                    out.add(target)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    out.discard(module)
    return out


@functools.cache
def _graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    return {name: _imports(name, path, known) for name, path in mods.items()}


def _strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm; the components with more than one module are the cycles."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    comps: list[list[str]] = []
    counter = 0

    def strong(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            comps.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return [c for c in comps if len(c) > 1]


def _package_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Cycles that a package's ``__init__`` re-exporting its own submodules cannot explain:
    an edge from a package to its own submodule is the normal re-export, so it is dropped."""
    pruned = {a: {b for b in bs if not b.startswith(a + ".")} for a, bs in graph.items()}
    return _strongly_connected(pruned)


def test_the_walker_finds_a_cycle() -> None:
    """The checker itself: a hand-made cycle is found, a chain is not."""
    assert _strongly_connected({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c"]]
    assert _strongly_connected({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_no_import_cycles() -> None:
    cycles = _package_cycles(_graph())
    assert cycles == [], "import cycles (in-function imports included): " + "; ".join(
        " <-> ".join(c) for c in cycles
    )


def test_layers_point_one_way() -> None:
    bad = sorted(
        f"{a} -> {b}"
        for a, bs in _graph().items()
        for b in bs
        if b.split(".")[0] not in ALLOWED[a.split(".")[0]] and b not in LEAVES
    )
    assert bad == []


def test_service_sub_packages_point_one_way() -> None:
    bad = sorted(
        f"{a} -> {b}"
        for a, bs in _graph().items()
        for b in bs
        for pkg, forbidden in SERVICE_FORBIDDEN.items()
        if (a == pkg or a.startswith(pkg + "."))
        and a not in APP_ASSEMBLIES
        and any(b == f or b.startswith(f + ".") for f in forbidden)
    )
    assert bad == []


def test_the_leaves_import_nothing_of_the_project() -> None:
    graph = _graph()
    assert {leaf: graph[leaf] for leaf in LEAVES} == {leaf: set() for leaf in LEAVES}


def test_the_service_sub_packages_exist() -> None:
    """The rule above is about real packages (a renamed one would make it pass vacuously)."""
    mods = _modules()
    assert set(SERVICE_FORBIDDEN) <= set(mods)


def test_wire_defaults_match_the_solver() -> None:
    """api_schemas may not import solvers (one-way layers), so the wire's default SOTDA
    direction is a copy of solvers.tension.DEFAULT_DIRECTION: this test keeps them equal."""
    from api_schemas.tension import DistributionRequest, PolygonRequest
    from solvers.tension import DEFAULT_DIRECTION

    for model in (DistributionRequest, PolygonRequest):
        assert tuple(model.model_fields["direction"].default) == DEFAULT_DIRECTION


def test_wire_bounds_match_the_solver() -> None:
    """The SOTDA probe direction is bounded alike on the wire and in the solver."""
    from api_schemas.limits import MAX_WRENCH
    from solvers.tension.stiffness_affine import MAX_PROBE

    assert MAX_PROBE == MAX_WRENCH


#: the compiled hot path's sub-package: its modules in import order (each imports only those
#: before it, solvers.tension modules outside the sub-package, and models)
KERNEL_ORDER = (
    "records",
    "compiled",
    "centry",
    "data",
    "plan",
    "polygon",
    "lean",
    "stream",
    "warmup",
)
#: the reference path and the entry points built on the kernel (only the stream's solver,
#: which finishes a kernel fallback on the reference path, imports one of them)
ENTRY_MODULES = {"solvers.tension.dispatch", "solvers.tension.batch", "solvers.tension.methods"}


def test_the_kernel_subpackage_is_layered() -> None:
    """solvers.tension.kernel: the package file imports nothing (so the reference path can
    import its modules and its stream module the reference path, without a cycle); each
    module imports only the kernel modules before it in KERNEL_ORDER; only ``stream`` reaches
    the entry modules; every module of the sub-package is in KERNEL_ORDER."""
    graph = _graph()
    prefix = "solvers.tension.kernel"
    found = {m.rpartition(".")[2] for m in graph if m.startswith(prefix + ".")}
    assert found == set(KERNEL_ORDER)
    assert {m for m in graph[prefix] if m.startswith("solvers")} == set()
    bad = []
    for i, name in enumerate(KERNEL_ORDER):
        module = f"{prefix}.{name}"
        for target in graph[module]:
            if target.startswith(prefix + "."):
                if target.rpartition(".")[2] not in KERNEL_ORDER[:i]:
                    bad.append(f"{module} -> {target}")
            elif target in ENTRY_MODULES and name != "stream":
                bad.append(f"{module} -> {target}")
    assert bad == []


def test_the_kernel_is_reached_through_the_tension_package() -> None:
    """Outside solvers.tension no module of the product imports the kernel sub-package: the
    service, the simulation and the other solvers use ``solvers.tension``'s public names."""
    bad = sorted(
        f"{a} -> {b}"
        for a, bs in _graph().items()
        for b in bs
        if b.startswith("solvers.tension.kernel") and not a.startswith("solvers.tension")
    )
    assert bad == []
