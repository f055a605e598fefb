"""The layering of the package, checked on every direct import (lazy ones included).

A module may import its own layer package and the layers below it, never one above nor a
peer on its own level. The README states the same order; this test holds both to LAYERS.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "pncw_cosim"

#: bottom to top; the names on one level are peers and may not import each other
LAYERS = (
    ("units", "version", "shipped", "files"),
    ("physics",),
    ("params",),
    ("metrics", "components"),
    ("fmu",),
    ("report",),
    ("master",),
    ("studies",),
    ("sweep",),
    ("twin",),
    ("cli", "__init__"),
    ("__main__",),  # the console script: signal handlers first, then the cli
)
LEVEL = {name: level for level, names in enumerate(LAYERS) for name in names}
#: layers below a layer that it still may not use: the master knows no physics
NOT_USED = {"master": ("physics", "components")}
#: third-party packages the layers an FMU embeds may use: none, the standard library only
EMBEDDED_LAYERS = ("units", "version", "physics", "params", "components")
EMBEDDED_MAY_IMPORT: set[str] = set()


def _modules():
    """(path, parts below the package) of every module, e.g. ("physics", "rig")."""
    for path in sorted(PACKAGE.rglob("*.py")):
        yield path, path.relative_to(PACKAGE).with_suffix("").parts


def _layer(parts: tuple[str, ...]) -> str:
    """The layer of the module ``parts`` below the package; the package itself is __init__."""
    head = parts[0] if parts else "__init__"
    is_module = (PACKAGE / head).is_dir() or (PACKAGE / f"{head}.py").is_file()
    return head if is_module else "__init__"  # a name the package defines (__version__)


def _imports(path: Path, parts: tuple[str, ...]):
    """(line, absolute module name) of every import statement of the module."""
    package = list(parts[:-1])  # the package a relative import starts from
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                yield node.lineno, node.module
                continue
            base = package[: len(package) - (node.level - 1)]
            target = [*base, *(node.module.split(".") if node.module else [])]
            if node.module is None:  # from . import x: x may be a module of that package
                for alias in node.names:
                    yield node.lineno, ".".join(["pncw_cosim", *target, alias.name])
            else:
                yield node.lineno, ".".join(["pncw_cosim", *target])


def _target_layer(module: str) -> str | None:
    """The layer of an imported module; None outside the package."""
    parts = module.split(".")
    return _layer(tuple(parts[1:])) if parts[0] == "pncw_cosim" else None


def test_every_module_has_a_layer():
    for path, parts in _modules():
        assert _layer(parts) in LEVEL, path


def test_imports_follow_the_layers():
    violations = []
    for path, parts in _modules():
        own = _layer(parts)
        for line, module in _imports(path, parts):
            target = _target_layer(module)
            if target is None or target == own:
                continue
            if LEVEL[target] >= LEVEL[own] or target in NOT_USED.get(own, ()):
                violations.append(f"{path.relative_to(ROOT)}:{line}: {own} imports {module}")
    assert not violations, "imports against the layer order:\n" + "\n".join(violations)


def test_the_embedded_layers_use_no_fmi_or_plotting_library():
    offending = []
    for path, parts in _modules():
        if _layer(parts) not in EMBEDDED_LAYERS:
            continue
        for line, module in _imports(path, parts):
            top = module.split(".")[0]
            if top != "pncw_cosim" and top not in EMBEDDED_MAY_IMPORT and not _stdlib(top):
                offending.append(f"{path.relative_to(ROOT)}:{line}: {module}")
    assert not offending, "\n".join(offending)


def _stdlib(name: str) -> bool:
    import sys

    return name in sys.stdlib_module_names or name == "__future__"


def layer_order_text() -> str:
    return " → ".join(", ".join(names) for names in LAYERS)


def test_readme_states_the_layer_order():
    readme = (ROOT / "README.md").read_text()
    stated = re.search(r"^Layers, bottom to top: (.+)$", readme, re.M)
    assert stated, "README.md has no line 'Layers, bottom to top: ...'"
    assert stated.group(1).strip().rstrip(".") == layer_order_text().replace(
        "__init__", "`pncw_cosim`"
    ).replace("__main__", "`__main__`")


def test_the_check_sees_a_violation(tmp_path):
    # the import resolver itself: an upward relative import is found
    module = tmp_path / "rig.py"
    module.write_text("from ..params import ParameterSet\nfrom .plant import X\n")
    found = list(_imports(module, ("physics", "rig")))
    assert found == [(1, "pncw_cosim.params"), (2, "pncw_cosim.physics.plant")]
    assert LEVEL[_target_layer(found[0][1])] > LEVEL["physics"]
