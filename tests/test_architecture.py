"""Structure rules the code keeps: imports point only down the layers, and functions stay short.

The layer order is read from docs/architecture.md (the line starting ``Layer order:``) so the document
and this test cannot drift apart. Every import counts, including those inside functions and under
``TYPE_CHECKING``: a lazy import up the layers is still a dependency up the layers.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "crawlerbench"
MAX_FUNCTION_LINES = 60


def layer_order() -> list[str]:
    """The layers bottom to top, as docs/architecture.md states them."""
    for line in (ROOT / "docs" / "architecture.md").read_text().splitlines():
        if line.startswith("Layer order:"):
            return [name.strip(" `.") for name in line.split(":", 1)[1].split("→")]
    raise AssertionError("docs/architecture.md has no 'Layer order:' line")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> str:
    """``crawlerbench.devices.epos4`` -> ``devices``; the root package and its own modules are themselves."""
    parts = module.split(".")
    if len(parts) == 1:
        return "crawlerbench"
    top = parts[1]
    return top if (PACKAGE / top).is_dir() or (PACKAGE / f"{top}.py").exists() else "crawlerbench"


def _imported_modules(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) for every import in the file, at any depth."""
    module = _module_name(path)
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            if node.module:
                found.append((node.lineno, name))
            else:  # ``from .. import x``: x is a module of that package or a name in its __init__
                found += [(node.lineno, f"{name}.{alias.name}") for alias in node.names]
    return [(line, name) for line, name in found if name.split(".")[0] == "crawlerbench"]


def _sources() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def test_every_package_has_a_place_in_the_layer_order() -> None:
    order = layer_order()
    assert len(order) == len(set(order)), order
    present = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    present |= {p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    present.add("crawlerbench")
    assert sorted(present - set(order)) == [], "place these in docs/architecture.md's 'Layer order:' line"


def test_imports_point_only_down_the_layers() -> None:
    rank = {name: i for i, name in enumerate(layer_order())}
    back_edges = []
    for path in _sources():
        here = _layer(_module_name(path))
        for line, target in _imported_modules(path):
            there = _layer(target)
            if there != here and rank[there] > rank[here]:
                back_edges.append(f"{path.relative_to(ROOT)}:{line}: {here} imports {target} ({there} is above)")
    assert back_edges == []


def test_the_import_walker_sees_function_level_and_relative_imports(tmp_path: Path) -> None:
    """The rule above cannot pass by not looking: a lazy relative import is found and resolved."""
    probe = PACKAGE / "runtime" / "loop.py"
    names = {name for _, name in _imported_modules(probe)}
    assert "crawlerbench.control.base" in names
    assert _layer("crawlerbench.errors") == "errors" and _layer("crawlerbench.trial.runner") == "trial"
    runner = {name for _, name in _imported_modules(PACKAGE / "trial" / "runner.py")}
    assert "crawlerbench.sim.plant" in runner  # imported inside run_trial, not at the top


# Functions still over the limit, each being split in its lane (issue 16). The list only shrinks: a
# function not on it that grows past the limit fails test_no_new_function_is_longer_than_sixty_lines.
BEING_SPLIT: set[str] = set()


def long_functions() -> dict[str, int]:
    """``path:name`` -> lines, for every function or method outside tests over MAX_FUNCTION_LINES."""
    offenders = {}
    for path in _sources():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    offenders[f"{path.relative_to(ROOT)}:{node.name}"] = length
    return offenders


def test_no_new_function_is_longer_than_sixty_lines() -> None:
    new = {name: n for name, n in long_functions().items() if name not in BEING_SPLIT}
    assert new == {}, f"split these below {MAX_FUNCTION_LINES} lines"


def test_no_function_is_longer_than_sixty_lines() -> None:
    assert long_functions() == {}
