"""The layering (README's Layout: core <- vehicle <- links <- processes), enforced by walking
the import statements of every module:

* imports go downward only: ``autopilot/core`` imports only core; ``autopilot/vehicle`` core
  and vehicle; ``autopilot/links`` core, vehicle and links; the processes
  (``autopilot/process.py``, ``autopilot/cli_common.py``) any of them; ``sitl/`` the autopilot
  and itself; ``tools/`` and ``tests/`` anything; nothing in ``autopilot/`` imports ``sitl``,
  ``tools`` or ``tests``;
* no import cycles between modules (module-level imports; ``if TYPE_CHECKING:`` imports are
  not executed and are left out of the cycle check, but obey the layers);
* no function-local import of a project module: optional dependencies (numba, dask, mcap ...)
  may be imported where they are needed, the project's own modules at the top;
* the links hold the vehicle through ``vehicle/surface.py``'s ``VehicleSurface``: no module in
  ``autopilot/links`` imports the ``Vehicle`` class (mypy then checks that they use nothing
  else of it).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("autopilot", "sitl", "tools", "tests")
ALLOWED = {  # layer -> the layers it may import
    "core": {"core"},
    "vehicle": {"core", "vehicle"},
    "links": {"core", "vehicle", "links"},
    "process": {"core", "vehicle", "links", "process"},
    "sitl": {"core", "vehicle", "links", "process", "sitl"},
    "tools": {"core", "vehicle", "links", "process", "sitl", "tools"},
    "tests": {"core", "vehicle", "links", "process", "sitl", "tools", "tests"},
}


def layer(module: str) -> str:
    parts = module.split(".")
    if parts[0] == "autopilot":
        if len(parts) > 1 and parts[1] in ("core", "vehicle", "links"):
            return parts[1]
        return "process"
    return parts[0]


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            name = ".".join(rel.parts)
            out[name.removesuffix(".__init__")] = path
    return out


def _resolve(node: ast.ImportFrom, module: str, is_pkg: bool) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".")
    base = base if is_pkg else base[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports(module: str, path: Path, known: set[str]
            ) -> tuple[list[tuple[str, int]], list[tuple[str, int]], list[tuple[str, int]]]:
    """(module-level, TYPE_CHECKING-only, function-local) imports of project modules."""
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"
    top: list[tuple[str, int]] = []
    typing_only: list[tuple[str, int]] = []
    local: list[tuple[str, int]] = []

    def targets(node: ast.Import | ast.ImportFrom) -> list[str]:
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            base = _resolve(node, module, is_pkg)
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                     for a in node.names]
        out = []
        for n in names:
            while n and n not in known:
                n = n.rpartition(".")[0]
            if n:
                out.append(n)
        return out

    def visit(node: ast.AST, where: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                dest = {"top": top, "typing": typing_only, "local": local}[where]
                dest += [(t, child.lineno) for t in targets(child)]
            elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                visit(child, "local")
            elif isinstance(child, ast.If) and where == "top" and \
                    "TYPE_CHECKING" in ast.unparse(child.test):
                for sub in child.body:
                    visit(ast.Module(body=[sub], type_ignores=[]), "typing")
                for sub in child.orelse:
                    visit(ast.Module(body=[sub], type_ignores=[]), "top")
            else:
                visit(child, where)

    visit(tree, "top")
    return top, typing_only, local


def graph() -> tuple[dict[str, list[tuple[str, int]]], list[str], list[str]]:
    mods = modules()
    known = set(mods)
    edges: dict[str, list[tuple[str, int]]] = {}
    upward: list[str] = []
    local_imports: list[str] = []
    for name, path in mods.items():
        top, typing_only, local = imports(name, path, known)
        edges[name] = [(t, ln) for t, ln in top if t != name]
        for t, ln in top + typing_only + local:
            if layer(t) not in ALLOWED[layer(name)]:
                upward.append(f"{path.relative_to(ROOT)}:{ln} ({layer(name)}) imports {t} "
                              f"({layer(t)})")
        local_imports += [f"{path.relative_to(ROOT)}:{ln} imports {t} inside a function"
                          for t, ln in local]
    return edges, upward, local_imports


def cycles(edges: dict[str, list[tuple[str, int]]]) -> list[list[str]]:
    """Every strongly connected component of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w, _ in edges.get(v, []):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            strong(v)
    return out


def test_imports_go_downward_only() -> None:
    _, upward, _ = graph()
    assert upward == []


def test_no_import_cycles() -> None:
    edges, _, _ = graph()
    assert cycles(edges) == []


def test_no_function_local_imports_of_project_modules() -> None:
    _, _, local = graph()
    assert local == []


def test_the_walk_sees_a_planted_cycle_and_upward_import() -> None:
    """The checks themselves: a two-module cycle and a core module importing links."""
    edges = {"autopilot.core.a": [("autopilot.core.b", 1)],
             "autopilot.core.b": [("autopilot.core.a", 1)], "autopilot.core.c": []}
    assert cycles(edges) == [["autopilot.core.a", "autopilot.core.b"]]
    assert layer("autopilot.links.can_node") not in ALLOWED[layer("autopilot.core.model")]
    assert layer("sitl.kernel") not in ALLOWED[layer("autopilot.process")]


def vehicle_class_imports() -> list[str]:
    """Modules of autopilot/links that import the name ``Vehicle`` from the vehicle layer."""
    found = []
    for module, path in modules().items():
        if layer(module) != "links":
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                    "autopilot.vehicle") and any(a.name == "Vehicle" for a in node.names):
                found.append(f"{module}:{node.lineno}")
    return found


def test_links_hold_the_vehicle_through_its_surface_only() -> None:
    assert vehicle_class_imports() == []
    assert "autopilot.links.mavlink.server" in modules()  # the walk does see the links
