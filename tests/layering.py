"""The package graph's rules, checked on the real import graph (ast over every module).

Used by ``tests/test_layers.py`` on the repository and on synthetic module trees (so the checks
are seen to fail).  The layers, bottom-up (README "Architecture"):

=========  ==========================================  =====================================
layer      modules                                      may import (besides itself)
=========  ==========================================  =====================================
data       ``hiergame_data``                            nothing of hiergame, no ROS
plumbing   ``hiergame_msgs_py``                         ``hiergame_msgs``, ROS
core       ``hiergame_planner`` (all but those below)   data; no ROS
msgs       ``hiergame_planner.msgs``                    data, core, plumbing, ``hiergame_msgs``
top        ``hiergame_planner.{nodes,harness,           everything below, ROS
           commands,cli,report,report_worker,
           report_paper,truth_report,foxglove}``
replay     ``replay`` (the ``replay_node`` executable)  everything below, ROS
=========  ==========================================  =====================================

Further rules: no import cycle between modules (every import counts, also a deferred one); an
import inside a function or under ``if TYPE_CHECKING`` only for start-up time, saying so with
the marker :data:`LAZY_MARKER` on its line; every hiergame package a distribution imports is
declared in its ``package.xml`` (``exec_depend``) and ``setup.py`` (``install_requires``), and
every ROS package in its ``package.xml``.
"""
from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

#: The comment a deferred import carries on its line (e.g. ``# lazy: start-up (matplotlib)``).
LAZY_MARKER = "# lazy: start-up"

#: Top-level names of ROS packages (imports of these are "ROS").
ROS = frozenset({"rclpy", "rcl_interfaces", "hiergame_msgs", "std_msgs", "builtin_interfaces",
                 "visualization_msgs", "rosgraph_msgs", "geometry_msgs", "launch", "launch_ros",
                 "rosidl_runtime_py", "ament_index_python"})

#: Modules of hiergame_planner above the core (module prefixes).
TOP = ("hiergame_planner.nodes", "hiergame_planner.harness", "hiergame_planner.commands",
       "hiergame_planner.cli", "hiergame_planner.report", "hiergame_planner.report_worker",
       "hiergame_planner.report_paper",
       "hiergame_planner.truth_report", "hiergame_planner.foxglove")

#: Layer -> the layers it may import (itself included).
ALLOWED = {
    "data": {"data"},
    "plumbing": {"plumbing"},
    "core": {"data", "core"},
    "msgs": {"data", "core", "msgs", "plumbing"},
    "top": {"data", "core", "msgs", "plumbing", "top"},
    "replay": {"data", "core", "msgs", "plumbing", "top", "replay"},
}
#: ROS message packages (the ``msgs`` layer converts to and from them).
MESSAGES = frozenset({"hiergame_msgs", "std_msgs", "builtin_interfaces", "visualization_msgs",
                      "rosgraph_msgs", "geometry_msgs"})
#: Layers that may import ROS packages (``msgs`` only the messages).
ROS_ALLOWED = {"plumbing": ROS, "msgs": MESSAGES, "top": ROS, "replay": ROS}


def layer_of(module: str) -> str | None:
    """The layer of a hiergame module, None for anything else (stdlib, third party, ROS)."""
    top = module.split(".")[0]
    if top == "hiergame_data":
        return "data"
    if top == "hiergame_msgs_py":
        return "plumbing"
    if top == "replay":
        return "replay"
    if top != "hiergame_planner":
        return None
    if module == "hiergame_planner.msgs" or module.startswith("hiergame_planner.msgs."):
        return "msgs"
    if any(module == p or module.startswith(p + ".") for p in TOP):
        return "top"
    return "core"


@dataclass(frozen=True)
class Import:
    """One import statement's target as seen from ``module`` (``file:line``)."""

    module: str
    target: str
    file: Path
    line: int
    deferred: bool  # inside a function or under TYPE_CHECKING
    marked: bool  # carries LAZY_MARKER
    text: str

    def where(self) -> str:
        """``file:line: module imports target (text)``, for failure messages."""
        return f"{self.file}:{self.line}: {self.module} imports {self.target} ({self.text})"


def modules_of(package_dir: Path) -> dict[str, Path]:
    """Module name -> file for every ``.py`` of the Python package at ``package_dir``."""
    out = {}
    for path in sorted(package_dir.rglob("*.py")):
        parts = path.relative_to(package_dir.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def imports_of(module: str, path: Path, known: set[str]) -> list[Import]:
    """Every import of one module, resolved to modules where ``known`` has them."""
    source = path.read_text(encoding="utf-8")
    lines = source.splitlines()
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out: list[Import] = []

    def add(node, target: str, deferred: bool) -> None:
        stmt = lines[node.lineno - 1:node.end_lineno]
        out.append(Import(module, target, path, node.lineno, deferred,
                          any(LAZY_MARKER in s for s in stmt), stmt[0].strip()))

    def visit(node, deferred: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = deferred or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                   ast.Lambda))
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                inner = True
            if isinstance(child, ast.Import):
                for alias in child.names:
                    add(child, alias.name, inner)
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    anchor = package.split(".")[:len(package.split(".")) - (child.level - 1)]
                    base = ".".join(anchor + ([child.module] if child.module else []))
                for alias in child.names:
                    sub = f"{base}.{alias.name}"
                    add(child, sub if sub in known else base, inner)
            visit(child, inner)

    visit(ast.parse(source, filename=str(path)), False)
    return out


def all_imports(package_dirs: list[Path]) -> list[Import]:
    """The imports of every module of the given Python package directories."""
    modules: dict[str, Path] = {}
    for d in package_dirs:
        modules.update(modules_of(d))
    seen: set[tuple[str, str, int]] = set()
    out = []
    for name, path in modules.items():
        for imp in imports_of(name, path, set(modules)):
            if (imp.module, imp.target, imp.line) not in seen:  # `from a import b, c`: once
                seen.add((imp.module, imp.target, imp.line))
                out.append(imp)
    return out


def layer_violations(imports: list[Import]) -> list[str]:
    """Imports going up (or sideways) a layer, or into ROS where the layer may not."""
    bad = []
    for imp in imports:
        here = layer_of(imp.module)
        there = layer_of(imp.target)
        if there is not None and there not in ALLOWED[here]:
            bad.append(f"{imp.where()}: layer {here} may not import layer {there}")
        elif imp.target.split(".")[0] in ROS and (
                imp.target.split(".")[0] not in ROS_ALLOWED.get(here, ())):
            bad.append(f"{imp.where()}: layer {here} may not import ROS")
    return bad


def deferred_violations(imports: list[Import]) -> list[str]:
    """Imports inside functions or under TYPE_CHECKING without the start-up marker."""
    return [f"{imp.where()}: deferred import without '{LAZY_MARKER}' (a cycle dodge? move it "
            "to the top or say why it is lazy)" for imp in imports if imp.deferred and not imp.marked]


def cycles(imports: list[Import]) -> list[list[str]]:
    """Strongly connected components (> 1 module, or a self-import) of the module graph."""
    graph: dict[str, set[str]] = {}
    for imp in imports:
        graph.setdefault(imp.module, set())
    for imp in imports:
        if imp.target in graph and imp.target != imp.module:
            graph[imp.module].add(imp.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def strong(v: str) -> None:  # Tarjan, recursive (the graph is a few hundred modules)
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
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
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return found


def cycle_report(imports: list[Import], component: list[str]) -> str:
    """The imports inside one cycle, each with file and line."""
    members = set(component)
    edges = [imp.where() for imp in imports if imp.module in members and imp.target in members]
    return "import cycle between " + ", ".join(component) + ":\n  " + "\n  ".join(edges)


def declared(distribution_dir: Path) -> tuple[set[str], set[str]]:
    """(package.xml exec_depends, setup.py install_requires) of one colcon/pip package."""
    xml = (distribution_dir / "package.xml").read_text(encoding="utf-8")
    exec_deps = set(re.findall(r"<(?:exec_)?depend>\s*([\w\-]+)\s*</", xml))
    setup = ast.parse((distribution_dir / "setup.py").read_text(encoding="utf-8"))
    requires: set[str] = set()
    for node in ast.walk(setup):
        if isinstance(node, ast.keyword) and node.arg == "install_requires":
            requires = {re.split(r"[<>=!~ ;\[]", r)[0] for r in ast.literal_eval(node.value)}
    return exec_deps, requires


def undeclared(imports: list[Import], distribution_dir: Path, python_package: str,
               hiergame: set[str]) -> list[str]:
    """Imports of ``python_package`` (in ``distribution_dir``) its manifests do not declare."""
    exec_deps, requires = declared(distribution_dir)
    bad = []
    for imp in imports:
        if imp.module.split(".")[0] != python_package:
            continue
        top = imp.target.split(".")[0]
        if top == python_package:
            continue
        if top in hiergame and (top not in exec_deps or top not in requires):
            bad.append(f"{imp.where()}: {top} missing from {distribution_dir}/package.xml "
                       "exec_depend or setup.py install_requires")
        elif top in ROS and top not in exec_deps:
            bad.append(f"{imp.where()}: {top} missing from {distribution_dir}/package.xml")
    return bad
