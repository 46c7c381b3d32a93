"""Layers point one way: only the CLI reaches into the commands, and the package's imports form no cycle.

Read from the source with ``ast`` (nothing is imported). Every import counts, at module level and
inside functions alike: a lazy import still makes the two modules depend on each other, so a
cycle through one is a cycle. ``if TYPE_CHECKING:`` blocks are left out (they never run). A name
a package exports lazily (``__getattr__ = lazy_exports(__name__, _EXPORTS)``) counts as an
import of the module that defines it, as it is at run time.
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE_FOLDERS = {"latent_gym": REPO / "latent_gym", "latent_gym.envs": REPO / "envs"}
"""Where each installed package's source lives (setup.py maps envs/ under latent_gym)."""


def _modules() -> dict[str, Path]:
    modules = {}
    for package, folder in PACKAGE_FOLDERS.items():
        for path in folder.rglob("*.py"):
            parts = path.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            if "envs" in parts and package == "latent_gym":
                continue  # the latent_gym/envs link, read from envs/ instead
            modules[".".join((package, *parts))] = path
    return modules


def _lazy_exports(modules: dict[str, Path]) -> dict[str, str]:
    """``package.Name`` -> ``package.module`` for the names packages export through ``lazy_exports``."""
    exports = {}
    for name, path in modules.items():
        if path.name != "__init__.py":
            continue
        tree = ast.parse(path.read_text())
        tables = {
            node.targets[0].id: node.value
            for node in tree.body
            if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name) and isinstance(node.value, ast.Dict)
        }
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "lazy_exports":
                table = node.args[1]
                table = tables.get(table.id) if isinstance(table, ast.Name) else table
                for key, value in zip(table.keys, table.values):
                    exports[f"{name}.{key.value}"] = f"{name}.{value.value}"
    return exports


def _imported_names(tree: ast.Module, package: str, modules: dict[str, Path], lazy: dict[str, str]):
    """Dotted names imported anywhere in ``tree`` (``from a import b`` gives ``a.b`` when b is a
    module, or the module a lazily exports b from)."""
    todo: list[ast.AST] = [tree]
    while todo:
        node = todo.pop()
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            todo.extend(node.orelse)
            continue
        todo.extend(ast.iter_child_nodes(node))
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            for alias in node.names:
                full = f"{base}.{alias.name}"
                yield full if full in modules else lazy.get(full, base)


def import_graph() -> dict[str, set[str]]:
    """Module -> the latent_gym modules it imports."""
    modules = _modules()
    lazy = _lazy_exports(modules)
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets = set()
        for imported in _imported_names(ast.parse(path.read_text()), package, modules, lazy):
            while imported and imported not in modules:
                imported = imported.rpartition(".")[0]
            if imported and imported != name:
                targets.add(imported)
        graph[name] = targets
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` (depth-first search), or None."""
    state: dict[str, str] = {}
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = "open"
        path.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == "open":
                return [*path[path.index(target) :], target]
            if target not in state and (found := visit(target)):
                return found
        state[node] = "done"
        path.pop()
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_graph_sees_the_package():
    graph = import_graph()
    assert "latent_gym.envs.franka.base" in graph["latent_gym.envs.franka.push"]  # envs/ is read as latent_gym.envs
    assert {"latent_gym.envs", "latent_gym.latent_envs"} <= graph["latent_gym"]
    assert "latent_gym.data.frame_pairs" in graph["latent_gym.scoring.proxies"]  # through data's lazy exports
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_only_the_cli_imports_the_commands():
    offenders = {
        module: sorted(target for target in targets if target.startswith("latent_gym.commands"))
        for module, targets in import_graph().items()
        if not module.startswith("latent_gym.commands") and module != "latent_gym.cli"
    }
    assert {module: targets for module, targets in offenders.items() if targets} == {}


def test_imports_form_no_cycle():
    assert _cycle(import_graph()) is None
