"""The layers of docs/architecture.md: each package imports only from the layers below it
(every import statement, function-level ones included), and no private name crosses a module."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "ocmsweep"

BELOW = {
    "errors": set(),
    "models": {"errors"},
    "core": {"errors", "models"},
    "config": {"errors", "models"},
    "sweeps": {"errors", "models", "core", "config", "suppression"},
    "suppression": {"errors", "models", "core"},
    "io": {"errors", "models", "core", "config", "sweeps", "suppression"},
    "plots": {"errors", "models", "core", "config", "sweeps", "suppression", "io"},
}
for _allowed in BELOW.values():       # ocmsweep/defaults.py imports nothing: every layer may
    _allowed.add("defaults")           # use it (the one place of the shared defaults)
BELOW["defaults"] = set()
BELOW["workflows"] = set(BELOW) | {"paper"}
BELOW["paper"] = set(BELOW) - {"paper"}
BELOW["api"] = set(BELOW)
BELOW["__init__"] = set(BELOW)
BELOW["cli"] = set(BELOW) | {"api"}
BELOW["__main__"] = {"cli"}


def _imports(path: Path):
    """(target layer, imported names) of every relative import inside the package."""
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
        package = parts
    else:
        package = parts[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[:len(package) - node.level + 1]
            full = base + (node.module.split(".") if node.module else [])
            names = [a.name for a in node.names]
            if len(full) == 1:                       # from . import x  (top level)
                for n in names:
                    is_module = (PKG / f"{n}.py").is_file() or (PKG / n).is_dir()
                    yield (n if is_module else "__init__"), full + [n], []
            else:
                yield full[1], full, names
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("ocmsweep."):
                    full = a.name.split(".")
                    yield full[1], full, []


def _layer(path: Path) -> str:
    rel = path.relative_to(PKG).parts
    return rel[0] if len(rel) > 1 else rel[0][:-3]


FILES = sorted(PKG.rglob("*.py"))


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(PKG)))
def test_imports_only_from_below(path):
    layer = _layer(path)
    allowed = BELOW.get(layer)
    assert allowed is not None, f"{layer!r} is not a layer of docs/architecture.md"
    bad = sorted({t for t, _, _ in _imports(path) if t != layer and t not in allowed})
    assert not bad, f"{layer} imports {bad} (allowed: {sorted(allowed)})"


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(PKG)))
def test_no_private_name_crosses_a_module(path):
    bad = [f"{'.'.join(full)}.{n}" for _, full, names in _imports(path) for n in names
           if n.startswith("_") and not n.startswith("__")]
    assert not bad, f"private names imported from other modules: {bad}"


def test_the_checker_sees_imports():
    """The parser finds both layer edges and private names (so the tests above can fail)."""
    seen = list(_imports(PKG / "sweeps" / "delay.py"))
    assert any(t == "core" for t, _, _ in seen) and any(t == "sweeps" for t, _, _ in seen)
    assert "errors" in {t for t, _, _ in _imports(PKG / "__init__.py")}
