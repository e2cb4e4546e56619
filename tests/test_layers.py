"""The package's layers import one way: each module only from its own layer or those below."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "gp_ctc"

# DESIGN.md's layout, bottom to top.
LAYERS = [
    {"archive", "errors", "files", "progress", "trajectory"},
    {"gp"},
    {"arms"},
    {"sim"},
    {"report"},
    {"scenarios", "run_config"},
    {"learning"},
    {"reproduce", "run_flags", "sweep", "cli"},
]


def _layer(unit: str) -> int:
    return next(i for i, names in enumerate(LAYERS) if unit in names)


def _unit(path: Path) -> str:
    """The top-level module or sub-package a file belongs to (``arms`` for arms/robot.py)."""
    return path.relative_to(PACKAGE).parts[0].removesuffix(".py")


def _imported_units(path: Path) -> set[str]:
    """Top-level gp_ctc units a module imports (at any depth in the file)."""
    package = path.relative_to(PACKAGE.parent).with_suffix("").parts[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                parts = [*base, *(node.module.split(".") if node.module else [])]
            else:
                parts = (node.module or "").split(".")
            if parts[0] != "gp_ctc":
                continue
            names = parts[1:2] or [alias.name for alias in node.names]
            found.update(names)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "gp_ctc" and len(parts) > 1:
                    found.add(parts[1])
    return found


MODULES = sorted(p for p in PACKAGE.rglob("*.py") if p != PACKAGE / "__init__.py")


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_module_imports_only_its_layer_and_below(path):
    """No module imports from a layer above its own (gp_ctc/__init__.py re-exports all)."""
    unit = _unit(path)
    above = {u for u in _imported_units(path) if u != unit and _layer(u) > _layer(unit)}
    assert not above, f"{path.relative_to(PACKAGE)} imports {sorted(above)} from above its layer"


def test_gp_library_holds_no_robotics():
    """gp_ctc.gp is a general sparse-GP library: it imports nothing but the ground floor."""
    for path in (PACKAGE / "gp").rglob("*.py"):
        assert _imported_units(path) - {"gp"} <= LAYERS[0], path


def test_every_unit_has_a_layer():
    """A new module or sub-package must be placed in LAYERS (and in DESIGN.md's layout)."""
    for path in MODULES:
        _layer(_unit(path))
