"""The layers import downwards only (docs/architecture.md): models <- fmus, cosim alone,
examples (and its ``pneusim`` command) on top of everything.

Read from the sources with ``ast``, every import anywhere in a module (inside functions
too, where a lazy import would otherwise hide an upward arrow).
"""
import ast

import pytest

from tests.fresh import ROOT

PACKAGES = ("models", "fmus", "cosim", "examples")
#: What each layer may not import.
FORBIDDEN = {
    "models": {"fmus", "cosim", "examples"},
    "fmus": {"cosim", "examples"},
    "cosim": {"models", "fmus", "examples"},   # generic FMI: any FMU user's master
}


def imported_packages(path):
    """The top-level names of the project's packages that ``path`` imports."""
    found = set()
    for node in ast.walk(ast.parse(path.read_bytes(), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue                     # a relative import stays in its own package
        found |= {n.split(".")[0] for n in names} & set(PACKAGES)
    return found


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_a_layer_imports_nothing_above_it(layer):
    bad = {str(p.relative_to(ROOT)): sorted(imported_packages(p) & FORBIDDEN[layer])
           for p in sorted((ROOT / layer).rglob("*.py"))}
    assert {p: b for p, b in bad.items() if b} == {}


def test_the_check_sees_a_lazy_import(tmp_path):
    """The check itself: an import inside a function counts as one at the top."""
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from fmus.build import build_all\n    import examples.paper\n")
    assert imported_packages(module) == {"fmus", "examples"}
