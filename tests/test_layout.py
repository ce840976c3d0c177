"""The package's layout rules, checked on the source: no import circle, no private name used across modules.

The import graph is built with ``ast`` from every import statement of every
module under ``pamtwin/``, function-level ones included (a circle closed
inside a function is still a circle between the modules' jobs).
"""
import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PKG = ROOT / "pamtwin"


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def _is_package(mod: str) -> bool:
    return MODULES.get(mod, pathlib.Path()).name == "__init__.py"


def _absolute(mod: str, node: ast.ImportFrom) -> str:
    """The module an ``ImportFrom`` names, relative imports resolved against ``mod``."""
    if not node.level:
        return node.module or ""
    base = mod.split(".") if _is_package(mod) else mod.split(".")[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _target(name: str) -> str | None:
    """The most specific pamtwin module that ``name`` (a dotted import path) executes."""
    parts = name.split(".")
    while parts and ".".join(parts) not in MODULES:
        parts.pop()
    return ".".join(parts) or None


def _imports(mod: str) -> list[tuple[str, str, int]]:
    """(imported module, imported name or '', line) for every pamtwin import in ``mod``."""
    tree = ast.parse(MODULES[mod].read_text(), str(MODULES[mod]))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, "", node.lineno) for a in node.names if a.name.split(".")[0] == "pamtwin"]
        elif isinstance(node, ast.ImportFrom):
            src = _absolute(mod, node)
            if src.split(".")[0] == "pamtwin":
                out += [(src, a.name, node.lineno) for a in node.names]
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the pamtwin modules it imports (``from a import b`` counts as ``a.b`` when b is a module)."""
    graph = {}
    for mod in MODULES:
        deps = set()
        for src, name, _ in _imports(mod):
            t = _target(f"{src}.{name}" if name and f"{src}.{name}" in MODULES else src)
            if t and t != mod:
                deps.add(t)
        graph[mod] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index, low, stack, on, comps = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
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
                comps.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph)))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(comps)


def _circle(graph, comp: set[str]) -> list[str]:
    """One circle through the first module of a component: a -> b -> ... -> a (breadth first)."""
    start = min(comp)
    prev, todo = {start: None}, [start]
    while todo:
        v = todo.pop(0)
        for w in sorted(graph[v] & comp):
            if w == start:
                path = [v]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])
                return [*reversed(path), start]
            if w not in prev:
                prev[w] = v
                todo.append(w)
    return sorted(comp)


def test_cycle_finder_finds_a_circle_and_only_circles():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert cycles(g) == [["a", "b", "c"]]
    assert _circle(g, {"a", "b", "c"}) == ["a", "b", "c", "a"]
    assert cycles({"a": {"b"}, "b": set()}) == []
    assert cycles({"a": {"b", "c"}, "b": {"a"}, "c": {"a"}, "d": {"e"}, "e": {"d"}}) == [["a", "b", "c"], ["d", "e"]]


def test_graph_sees_function_level_and_relative_imports():
    g = import_graph()
    assert "pamtwin.campaigns.spec" in g["pamtwin.campaigns.plan"]          # top-level import
    assert "pamtwin.run.closed_loop" in g["pamtwin.campaigns.plan"]         # function-level import
    assert "pamtwin.cli.sweep" in MODULES and g["pamtwin.cli.sweep"] >= {"pamtwin.campaigns"}


def test_no_import_cycle():
    graph = import_graph()
    found = cycles(graph)
    assert not found, "import circles:\n" + "\n".join(
        f"{' -> '.join(_circle(graph, set(c)))}  (all in the circle: {', '.join(c)})" for c in found)


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _dotted(node) -> str | None:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    return ".".join([node.id, *reversed(parts)])


def private_uses(mod: str) -> list[str]:
    """``from pamtwin.x import _name`` and ``x._name`` (x another pamtwin module) in ``mod``."""
    out = []
    path = MODULES[mod]
    where = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
    tree = ast.parse(MODULES[mod].read_text(), str(MODULES[mod]))
    aliases = {}                                        # local name -> the pamtwin module it is bound to
    for src, name, line in _imports(mod):
        if name and _private(name) and f"{src}.{name}" not in MODULES and _target(src) != mod:
            out.append((line, f"{where}:{line}: from {src} import {name}"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "pamtwin":
                    aliases[a.asname or a.name.split(".")[0]] = a.name if a.asname else a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            src = _absolute(mod, node)
            for a in node.names:
                if f"{src}.{a.name}" in MODULES:
                    aliases[a.asname or a.name] = f"{src}.{a.name}"
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            chain = _dotted(node.value)
            if chain is None or chain.split(".")[0] not in aliases:
                continue
            first, *rest = chain.split(".")
            target = ".".join([aliases[first], *rest])
            if target in MODULES and target != mod:
                out.append((node.lineno, f"{where}:{node.lineno}: {chain}.{node.attr}"))
    return [text for _, text in sorted(out)]


def test_private_finder_sees_both_forms(tmp_path, monkeypatch):
    probe = ("from pamtwin.run.loop import _x\nimport pamtwin.run.closed_loop as cl\nfrom pamtwin.run import loop\n"
             "import pamtwin.run.signals\ncl._hinf(1)\nloop._y\npamtwin.run.signals._z\ncl.__name__\n")
    monkeypatch.setitem(MODULES, "pamtwin.campaigns.probe", tmp_path / "probe.py")
    (tmp_path / "probe.py").write_text(probe)
    found = private_uses("pamtwin.campaigns.probe")
    assert [f.split(": ", 1)[1] for f in found] == [
        "from pamtwin.run.loop import _x", "cl._hinf", "loop._y", "pamtwin.run.signals._z"], found


def test_no_private_cross_module_import():
    found = [f for mod in MODULES for f in private_uses(mod)]
    assert not found, "private names used across modules:\n" + "\n".join(found)


CAMPAIGNS = sorted(m for m in MODULES if m.split(".")[:2] == ["pamtwin", "campaigns"])
#: what each campaigns module must not import (its function-level imports keep these out).
#: numpy is allowed: the scenario's signals, which a plan resolves, are numpy code.
HEAVY = {"campaigns": ("mujoco", "distributed", "matplotlib"),
         "spec": ("mujoco", "distributed", "matplotlib"),
         "plan": ("mujoco", "distributed", "matplotlib"),
         "table": ("mujoco", "distributed", "matplotlib"),
         "worker": ("mujoco", "distributed", "matplotlib"),
         "runner": ("mujoco", "distributed", "matplotlib"),
         "plots": ("mujoco", "distributed", "matplotlib"),
         "report": ("mujoco", "distributed", "matplotlib")}


@pytest.mark.parametrize("mod", CAMPAIGNS)
def test_each_campaigns_module_imports_alone_and_light(mod):
    """In a fresh interpreter each module imports by itself (an import circle would fail one of them)."""
    heavy = HEAVY[mod.rsplit(".", 1)[1]]
    code = f"import sys, {mod}; print(' '.join(m for m in {heavy!r} if m in sys.modules))"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "", f"{mod} imports {res.stdout.strip()}"


@pytest.mark.parametrize("module", ["pamtwin", "pamtwin.physics", "pamtwin.params", "controllers",
                                    "controllers.export", "pamtwin.campaigns"])
def test_imports_without_mujoco(module):
    """The physics, the parameters and the controllers need no MuJoCo (pamtwin's exports are lazy)."""
    code = f"import sys; sys.modules['mujoco'] = None; import {module}"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert res.returncode == 0, res.stderr.strip().splitlines()[-1:]
