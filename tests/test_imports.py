"""The import structure, read from the source: no import cycles, and the layers' rules.

Every ``import`` statement counts, at module level, inside functions and under ``TYPE_CHECKING`` alike. A module
that calls ``importlib`` also imports the package modules that its string constants name (``"rd2_envs.mounts.arm"``,
``"sb3_rd2.rd2:RD2"``): that is how plugin lists and lazy attributes are written here.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sb3_rd2", "rd2_envs")

#: The shell: commands and experiment tooling. The algorithm core and the shared code never import it.
SHELL = ("sb3_rd2.cli", "sb3_rd2.commands", "sb3_rd2.zoo", "sb3_rd2.compare", "sb3_rd2.training", "sb3_rd2.pbt",
         "sb3_rd2.evaluation")  # fmt: skip
CORE = ("sb3_rd2.rd2", "sb3_rd2.common", "sb3_rd2.apex_ddpg")

#: What tasks never import: the mounts, and the tool and its sensor (what mounts use).
MOUNT_SIDE = ("rd2_envs.mounts", "rd2_envs.tool")

# --- known exceptions -------------------------------------------------------------------------------------------
# The one list of the exceptions that exist and are still to be removed (issue 12, "rd2_envs owns its names").
# Whoever removes one deletes its entry: the tests fail while an entry names something that is gone.

#: Import cycles, as the sets of modules that import each other.
KNOWN_CYCLES: set[frozenset[str]] = set()
#: Task modules that import the mount side (none since the parts vocabulary moved to rd2_envs/parts.py).
KNOWN_TASK_IMPORTS: set[tuple[str, str]] = set()
# ----------------------------------------------------------------------------------------------------------------


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(path): path for package in PACKAGES for path in sorted((ROOT / package).rglob("*.py"))}


def _resolve(name: str, known: dict[str, Path]) -> str | None:
    """The most specific module of the packages that ``name`` (a module or ``module.attribute``) refers to."""
    while name and name not in known:
        name = name.rpartition(".")[0]
    return name or None


def imports(module: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The package modules that ``module`` imports."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str | None] = set()
    uses_importlib = False
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(_resolve(alias.name, known) for alias in node.names)
            uses_importlib |= any(alias.name == "importlib" for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            uses_importlib |= base == "importlib"
            found.update(_resolve(f"{base}.{alias.name}", known) for alias in node.names)
    if uses_importlib:
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.startswith(PACKAGES):
                name = node.value.split(":")[0]
                if name in known:
                    found.add(name)
    found.discard(None)
    found.discard(module)
    return found  # type: ignore[return-value]


def import_graph() -> dict[str, set[str]]:
    known = modules()
    return {module: imports(module, path, known) for module, path in known.items()}


def cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[frozenset[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for successor in graph.get(node, ()):
            if successor not in index:
                visit(successor)
                low[node] = min(low[node], low[successor])
            elif successor in on_stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(frozenset(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def _in(module: str, prefixes: tuple[str, ...]) -> bool:
    return any(module == prefix or module.startswith(prefix + ".") for prefix in prefixes)


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return import_graph()


def test_the_reader_sees_imports_of_every_kind(graph) -> None:
    assert "sb3_rd2.training.entry" in graph["sb3_rd2.training.build"]  # module level
    assert "sb3_rd2.evaluation" in graph["sb3_rd2.compare"]  # inside a function
    assert "sb3_rd2.rd2" in graph["sb3_rd2"]  # a lazy attribute through importlib
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [frozenset("abc")]


def test_no_module_imports_itself_around_a_loop(graph) -> None:
    found = set(cycles(graph))
    new = [sorted(cycle) for cycle in found - KNOWN_CYCLES]
    assert not new, f"import cycles: {new}"
    gone = [sorted(cycle) for cycle in KNOWN_CYCLES - found]
    assert not gone, f"these cycles are gone; remove their entries from KNOWN_CYCLES: {gone}"


def test_the_environments_never_import_the_algorithms(graph) -> None:
    wrong = {module: sorted(t for t in targets if _in(t, ("sb3_rd2",))) for module, targets in graph.items()}
    assert not {module: targets for module, targets in wrong.items() if _in(module, ("rd2_envs",)) and targets}


def test_the_core_never_imports_the_shell(graph) -> None:
    wrong = {
        module: sorted(target for target in targets if _in(target, SHELL))
        for module, targets in graph.items()
        if _in(module, CORE)
    }
    assert not {module: targets for module, targets in wrong.items() if targets}


def test_tasks_never_import_the_mount_side(graph) -> None:
    found = {
        (module, target)
        for module, targets in graph.items()
        if _in(module, ("rd2_envs.tasks",))
        for target in targets
        if _in(target, MOUNT_SIDE)
    }
    new = sorted(found - KNOWN_TASK_IMPORTS)
    assert not new, f"tasks import the mount side: {new}"
    gone = sorted(KNOWN_TASK_IMPORTS - found)
    assert not gone, f"these imports are gone; remove their entries from KNOWN_TASK_IMPORTS: {gone}"
