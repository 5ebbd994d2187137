"""The layers, bottom to top: controller (the laws, the models, the runtime contract),
drivers (the hardware interface, the real drivers, the emulator), telemetry, dashboards,
rig. No module imports from a layer above its own, at module level or inside a
function, and no modules import each other round in a cycle."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("controller", "drivers", "telemetry", "dashboards", "rig")


def _modules() -> dict[str, Path]:
    mods = {}
    for layer in LAYERS:
        for f in (ROOT / layer).rglob("*.py"):
            parts = f.relative_to(ROOT).with_suffix("").parts
            mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return mods


def _imports(mods: dict[str, Path]) -> dict[str, set[str]]:
    """Each module's imports of the project's modules (any depth in the module's code)."""

    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    edges: dict[str, set[str]] = {}
    for name, path in mods.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([node.module] if node.module else []))
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            else:
                continue
            found |= {r for t in targets if (r := resolve(t)) is not None and r != name}
        edges[name] = found
    return edges


def _cycles(edges: dict[str, set[str]]) -> list[set[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(comp)

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_no_module_imports_from_a_layer_above_its_own():
    edges = _imports(_modules())
    rank = {layer: i for i, layer in enumerate(LAYERS)}
    upward = sorted((a, b) for a, bs in edges.items() for b in bs if rank[b.split(".")[0]] > rank[a.split(".")[0]])
    assert upward == []


def test_no_import_cycles():
    assert _cycles(_imports(_modules())) == []


def test_the_walk_finds_imports_and_cycles():
    """The checker itself, on a made-up graph and on imports it must see."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [{"a", "b", "c"}]
    assert _cycles({"a": {"b"}, "b": set()}) == []
    edges = _imports(_modules())
    assert "controller.contract" in edges["drivers.interface"]  # a module-level import
    assert "rig.cli" in edges["rig.robots.registry"]  # an import inside a function
