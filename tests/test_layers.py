"""The layers, bottom to top: controller (the laws, the models, the runtime contract),
drivers (the hardware interface, the real drivers, the simulator), telemetry,
dashboards, rig. No module imports from a layer above its own, at module level or inside
a function; no modules, and no packages, import each other round in a cycle; and an
import inside a function is only for a heavy optional dependency (``HEAVY``, or a
module of ours that imports one), so a command loads what it uses and nothing hides a
cycle."""

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("controller", "drivers", "telemetry", "dashboards", "rig")
#: the dependencies a function may import where it needs them: the telemetry stack
#: (zenoh, mcap), plotting and dashboards, the buses, the references the tests compare
#: against, and what only one command uses
HEAVY = frozenset(
    {
        "zenoh",
        "mcap",
        "matplotlib",
        "bokeh",
        "tornado",
        "foxglove",
        "playwright",
        "websockets",
        "scipy",
        "skfuzzy",
        "filterpy",
        "canopen",
        "can",
        "pymavlink",
        "pydantic",
        "jsonschema",
        "cryptography",
        "rosbags",
    }
)


def _modules() -> dict[str, Path]:
    mods = {}
    for layer in LAYERS:
        for f in (ROOT / layer).rglob("*.py"):
            parts = f.relative_to(ROOT).with_suffix("").parts
            mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return mods


def _statements(source: str, package: str):
    """(targets, inside_a_function) for each import statement of a module's source."""
    tree = ast.parse(source)
    inner = {
        id(n)
        for f in ast.walk(tree)
        if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
        for n in ast.walk(f)
        if isinstance(n, (ast.Import, ast.ImportFrom))
    }
    for node in ast.walk(tree):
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
        yield targets, id(node) in inner, node.lineno


def _resolver(mods):
    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    return resolve


def _package(name: str, path: Path) -> str:
    return name if path.name == "__init__.py" else name.rpartition(".")[0]


def _imports(mods: dict[str, Path], *, inner: bool = True) -> dict[str, set[str]]:
    """Each module's imports of the project's modules (any depth in the module's code;
    ``inner=False``: at module level only)."""
    resolve = _resolver(mods)
    edges: dict[str, set[str]] = {}
    for name, path in mods.items():
        found = set()
        for targets, in_function, _ in _statements(path.read_text(), _package(name, path)):
            if inner or not in_function:
                found |= {r for t in targets if (r := resolve(t)) is not None and r != name}
        edges[name] = found
    return edges


def _packages(edges: dict[str, set[str]], depth: int = 2) -> dict[str, set[str]]:
    """The module graph folded to packages ``depth`` deep (rig.runtime, drivers.sim...)."""
    fold = ".".join
    out: dict[str, set[str]] = {}
    for a, bs in edges.items():
        pa = fold(a.split(".")[:depth])
        out.setdefault(pa, set()).update(pb for b in bs if (pb := fold(b.split(".")[:depth])) != pa)
    return out


def _heavy_modules(mods: dict[str, Path]) -> set[str]:
    """The project's modules that import a ``HEAVY`` dependency at module level, directly
    or through another of ours."""
    direct, edges = set(), _imports(mods, inner=False)
    for name, path in mods.items():
        for targets, in_function, _ in _statements(path.read_text(), _package(name, path)):
            if not in_function and targets[0].split(".")[0] in HEAVY:
                direct.add(name)
    heavy, changed = set(direct), True
    while changed:
        changed = False
        for a, bs in edges.items():
            if a not in heavy and bs & heavy:
                heavy.add(a)
                changed = True
    return heavy


def _light_function_imports(mods: dict[str, Path]) -> list[str]:
    """Imports inside functions of anything but a ``HEAVY`` dependency or a module of
    ours that imports one (the standard library is always light enough)."""
    resolve, heavy, out = _resolver(mods), _heavy_modules(mods), []
    for name, path in mods.items():
        for targets, in_function, line in _statements(path.read_text(), _package(name, path)):
            root = targets[0].split(".")[0]
            if not in_function or root in HEAVY or root in sys.stdlib_module_names:
                continue
            ours = {r for t in targets if (r := resolve(t)) is not None}
            if root not in LAYERS or not ours & heavy:
                out.append(f"{path.relative_to(ROOT)}:{line}: {targets[0]}")
    return out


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


def test_no_package_import_cycles():
    edges = _imports(_modules())
    assert _cycles(_packages(edges)) == [] and _cycles(_packages(edges, depth=3)) == []


def test_function_level_imports_only_for_heavy_dependencies():
    assert _light_function_imports(_modules()) == []


def test_the_walk_finds_imports_and_cycles():
    """The checker itself, on a made-up graph and on imports it must see."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [{"a", "b", "c"}]
    assert _cycles({"a": {"b"}, "b": set()}) == []
    edges = _imports(_modules())
    assert "controller.contract" in edges["drivers.interface"]  # a module-level import
    assert "telemetry.publisher" in edges["rig.commands.control"]
    assert _packages({"a.x.m": {"a.y.n"}, "a.y.n": {"a.x.k"}, "a.x.k": set()}) == {"a.x": {"a.y"}, "a.y": {"a.x"}}
    found = list(_statements("import os\ndef f():\n    from zenoh import Config\n    import numpy\n", "p"))
    assert [(t[0], inside) for t, inside, _ in found] == [("os", False), ("zenoh", True), ("numpy", True)]
    heavy = _heavy_modules(_modules())
    assert "telemetry.session" in heavy and "controller.contract" not in heavy  # zenoh; nothing heavy
