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


#: cosim's own modules in layers, top to bottom (docs/architecture.md): a module
#: imports only modules of the layers below its own (view/ counts as one module)
COSIM_LAYERS = (("__main__",), ("cli",), ("__init__",), ("studies",), ("view",), ("api",),
                ("guards",), ("text", "plot"), ("resolve",), ("bindings",),
                ("execution", "observers", "isolate"), ("algorithm",), ("fastloop",),
                ("executor",), ("plan",), ("graph", "slave"),
                ("native",), ("ssp",), ("sspwrite",), ("sspxml",), ("clib",),
                ("modeldesc", "units", "cache", "figures"), ("system",),
                ("errors", "interrupts", "messages"))


def cosim_imports(path):
    """The modules of cosim (their first name below ``cosim``) that ``path`` imports;
    ``from . import __version__`` (the package's own attribute) is not one."""
    parts = path.relative_to(ROOT).with_suffix("").parts   # ("cosim", "view", "run")
    found = set()
    for node in ast.walk(ast.parse(path.read_bytes(), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.level:
            package = parts[:len(parts) - node.level]
            module = package + tuple((node.module or "").split(".") if node.module else ())
            names = [module + (a.name,) for a in node.names] if not node.module else [module]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [tuple(node.module.split("."))]
        elif isinstance(node, ast.Import):
            names = [tuple(a.name.split(".")) for a in node.names]
        else:
            continue
        found |= {n[1] for n in names if len(n) > 1 and n[0] == "cosim"
                  and n[1] != "__version__"}
    return found


def test_cosim_modules_import_only_the_layers_below_them():
    layer = {m: i for i, ms in enumerate(COSIM_LAYERS) for m in ms}
    paths = sorted((ROOT / "cosim").rglob("*.py"))
    own = {p.relative_to(ROOT / "cosim").parts[0].removesuffix(".py") for p in paths}
    assert own == set(layer), "a module of cosim/ missing from COSIM_LAYERS, or gone"
    upward = {}
    for path in paths:
        name = path.relative_to(ROOT / "cosim").parts[0].removesuffix(".py")
        bad = sorted(m for m in cosim_imports(path) if m != name and layer[m] <= layer[name])
        if bad:
            upward[str(path.relative_to(ROOT))] = bad
    assert upward == {}
