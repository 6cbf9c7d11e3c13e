"""The shape of the code, checked with ``ast``: one import direction, no cycles, small modules.

core ``marl/`` <- ``envs/`` <- ``policies/`` <- ``marl/app/`` (DESIGN.md): no module of
``marl/`` outside ``marl/app/`` imports ``envs`` or ``policies``; ``envs/`` imports no
``policies``; nothing below the app imports ``marl.app``; and the project's modules have no
import cycle, counting the imports written inside functions too (a function-level import
must never be a way to dodge one).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("marl", "envs", "policies")
MAX_LINES = 600


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for package in PACKAGES for p in sorted((ROOT / package).rglob("*.py"))}


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Every project module ``name`` imports (top level or inside functions), resolved to module names."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            # ``from X import Y`` depends on the module X.Y where there is one, else on X.
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base for alias in node.names]
        else:
            continue
        for target in targets:
            # The longest project module the import names (``import envs.registry.x`` -> envs.registry).
            parts = target.split(".")
            for k in range(len(parts), 0, -1):
                candidate = ".".join(parts[:k])
                if candidate in MODULES:
                    if candidate != name:
                        found.add(candidate)
                    break
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(module: str) -> str:
    if module == "marl.app" or module.startswith("marl.app."):
        return "app"
    return module.split(".")[0]


#: What each layer may import (besides itself).
ALLOWED = {"marl": {"marl"}, "envs": {"envs", "marl"}, "policies": {"policies", "envs", "marl"}, "app": {"app", "marl", "envs", "policies"}}


def test_the_modules_were_found():
    assert {"marl.arena", "marl.app.cli", "envs.registry", "policies.registry"} <= set(MODULES)
    assert "envs.registry" in GRAPH["marl.app.commands.train"]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down_only(module):
    wrong = sorted(m for m in GRAPH[module] if _layer(m) not in ALLOWED[_layer(module)])
    assert not wrong, f"{module} ({_layer(module)}) imports {wrong}, against core <- envs <- policies <- app"


def test_no_import_cycles_among_the_projects_modules():
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    cycles = []

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(GRAPH[node]):
            if state.get(nxt) == 1:
                cycles.append(path[path.index(nxt) :] + [nxt] if nxt in path else [node, nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = 2

    for module in sorted(GRAPH):
        if module not in state:
            visit(module, [module])
    assert not cycles, f"import cycles: {cycles}"


def test_the_checker_sees_a_cycle_and_a_wrong_direction(tmp_path):
    """The checks above can fail: a planted core -> envs import and a two-module cycle are caught."""
    global GRAPH
    saved = GRAPH
    try:
        GRAPH = {**saved, "marl.floorplan": saved["marl.floorplan"] | {"envs.registry"}}
        with pytest.raises(AssertionError, match="against core"):
            test_imports_point_down_only("marl.floorplan")
        GRAPH = {**saved, "marl.geometry": saved["marl.geometry"] | {"marl.sensing"}}
        with pytest.raises(AssertionError, match="import cycles"):
            test_no_import_cycles_among_the_projects_modules()
    finally:
        GRAPH = saved


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_source_file_over_600_lines(module):
    lines = len(MODULES[module].read_text().splitlines())
    assert lines <= MAX_LINES, f"{MODULES[module].relative_to(ROOT)} has {lines} lines (at most {MAX_LINES})"


# --- an env is a folder ---------------------------------------------------------------------------

#: Every env package (``envs/<env>/``); its own code lives there, in ``policies/<env>/`` and in its
#: versioned shims (``envs/<env>_v0.py``, PettingZoo style).
ENV_NAMES = sorted(p.name for p in (ROOT / "envs").iterdir() if (p / "__init__.py").is_file())


def _env_of(module: str) -> str | None:
    """The env whose folders (or shims) hold ``module``, or None for shared code."""
    parts = module.split(".")
    if parts[0] in ("envs", "policies") and len(parts) > 1:
        head = parts[1]
        for env in ENV_NAMES:
            if head == env or (parts[0] == "envs" and head.startswith(f"{env}_v") and head[len(env) + 2:].isdigit()):
                return env
    return None


def _strings(path: Path) -> list[str]:
    """The string constants of a module that are not docstrings (what code compares or imports by name)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                docstrings.add(id(first.value))
    return [node.value for node in ast.walk(tree) if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings]


STRINGS = {name: _strings(path) for name, path in MODULES.items()}


def test_the_env_packages_were_found():
    assert {"warehouse", "hide_and_seek"} <= set(ENV_NAMES)
    assert _env_of("envs.warehouse_v0") == _env_of("policies.warehouse.planner") == "warehouse"
    assert _env_of("envs.hide_and_seek_v1") == "hide_and_seek" and _env_of("envs.registry") is None


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_env_is_named_or_imported_outside_its_folders(module):
    """Core, the generic learners, the app and the other envs neither import an env's modules nor
    name it in code (a registry or a compare by name): each env registers itself from its folders."""
    own = _env_of(module)
    foreign = sorted(m for m in GRAPH[module] if _env_of(m) not in (None, own))
    assert not foreign, f"{module} imports {foreign}: an env's modules are imported only from its own folders"
    named = sorted({env for text in STRINGS[module] for env in ENV_NAMES if env != own and env in text})
    assert not named, f"{module} names the env(s) {named} in its code: outside an env's folders only the registries know it"


def test_the_checker_sees_an_env_named_or_imported_outside_its_folders():
    """The check above can fail: a planted core -> envs.warehouse import and a planted name compare are caught."""
    global GRAPH, STRINGS
    saved_graph, saved_strings = GRAPH, STRINGS
    try:
        GRAPH = {**saved_graph, "marl.render": saved_graph["marl.render"] | {"envs.warehouse.layouts"}}
        with pytest.raises(AssertionError, match="an env's modules are imported only from its own folders"):
            test_no_env_is_named_or_imported_outside_its_folders("marl.render")
        STRINGS = {**saved_strings, "policies.encoders": [*saved_strings["policies.encoders"], "hide_and_seek"]}
        with pytest.raises(AssertionError, match=r"names the env\(s\) \['hide_and_seek'\]"):
            test_no_env_is_named_or_imported_outside_its_folders("policies.encoders")
        GRAPH = {**saved_graph, "policies.hide_and_seek.scripted": saved_graph["policies.hide_and_seek.scripted"] | {"envs.warehouse.mdp"}}
        with pytest.raises(AssertionError, match="imports"):
            test_no_env_is_named_or_imported_outside_its_folders("policies.hide_and_seek.scripted")
    finally:
        GRAPH, STRINGS = saved_graph, saved_strings
