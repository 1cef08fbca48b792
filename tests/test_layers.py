"""The package's layers: every import runs one way (down), read from the source with `ast`.

A module may import the modules of its own layer and of the layers below it, never above
(imports inside functions count too; only ``if TYPE_CHECKING:`` imports, which never run, are
exempt). The widgets sit above the core and use its public names only; the command line sits
on top (``haptic-click view`` serves the viewer).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

LAYERS = [
    "haptic_click._moved",  # the old import paths: imports nothing of the package at module level
    "haptic_click.store.fileio",  # standard library only: every layer writes files through it
    "haptic_click.sim",
    "haptic_click.data",
    "haptic_click.models",
    "haptic_click.store",
    "haptic_click.learn",
    "haptic_click.control",
    "haptic_click.evaluate",
    "haptic_click.reproduce",
    "haptic_click.widgets",
    "haptic_click.cli",
]
"""Bottom to top; a module belongs to the longest entry that prefixes its name."""


def layer(module: str) -> int:
    if module == "haptic_click":
        return len(LAYERS)  # the package's front (lazy names, PEP 562): above every layer
    best = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len, default=None)
    if best is None:
        raise AssertionError(f"{module} belongs to no layer: add its package to LAYERS")
    return LAYERS.index(best)


def module_name(path: Path) -> tuple[str, bool]:
    rel = path.relative_to(REPO).with_suffix("")
    parts = rel.parts if rel.parts[0] == "haptic_click" else ("haptic_click",) + rel.parts
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def sources() -> list[Path]:
    return sorted(p for d in ("haptic_click", "widgets") for p in (REPO / d).rglob("*.py"))


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return skip


def imports(path: Path) -> list[tuple[int, str, list[str]]]:
    """(line, imported module, names) of every import of `path` that can run."""
    here, is_pkg = module_name(path)
    tree = ast.parse(path.read_text(), str(path))
    skip = _type_checking_nodes(tree)
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".") if is_pkg else here.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod, [a.name for a in node.names]))
    return out


def _internal(module: str, names: list[str]) -> list[str]:
    """The package modules an import statement reaches (``from pkg import sub`` reaches ``pkg.sub``)."""
    if module != "haptic_click" and not module.startswith("haptic_click."):
        return []
    subs = [
        f"{module}.{n}"
        for n in names
        if (REPO / (f"{module}.{n}".replace(".", "/") + ".py")).exists()
        or (REPO / f"{module}.{n}".replace(".", "/")).is_dir()
    ]
    return subs or [module]


def test_every_import_runs_down_the_layers():
    wrong = []
    for path in sources():
        here, _ = module_name(path)
        mine = layer(here)
        for line, module, names in imports(path):
            for target in _internal(module, names):
                if target == "haptic_click" and (
                    (names and set(names) <= {"__version__"}) or here.startswith("haptic_click.widgets")
                ):
                    continue  # the version string; the widgets are users of the public front
                if layer(target) > mine:
                    wrong.append(
                        f"{path.relative_to(REPO)}:{line} ({LAYERS[mine]}) imports {target} "
                        f"({LAYERS[layer(target)]}), a layer above"
                    )
    assert not wrong, "imports against the layers:\n" + "\n".join(wrong)


def test_the_simulator_imports_nothing_of_the_package_above_it():
    for path in (REPO / "haptic_click" / "sim").rglob("*.py"):
        for line, module, names in imports(path):
            for target in _internal(module, names):
                assert target.startswith(("haptic_click.sim", "haptic_click._moved")), (
                    f"{path.relative_to(REPO)}:{line} imports {target}"
                )


def test_the_widgets_use_public_names_of_the_core_only():
    wrong = []
    for path in (REPO / "widgets").rglob("*.py"):
        here, _ = module_name(path)
        for line, module, names in imports(path):
            if module.startswith("haptic_click") and not module.startswith("haptic_click.widgets"):
                private = [n for n in names if n.startswith("_")] + [p for p in module.split(".") if p.startswith("_")]
                if private:
                    wrong.append(f"{path.relative_to(REPO)}:{line} imports {private} from {module}")
        tree = ast.parse(path.read_text())
        core_aliases = {
            a.asname or a.name
            for n in ast.walk(tree)
            if isinstance(n, (ast.Import, ast.ImportFrom))
            for a in n.names
            if (getattr(n, "module", None) or a.name).startswith("haptic_click")
            and not (getattr(n, "module", None) or a.name).startswith("haptic_click.widgets")
        }
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
                and isinstance(node.value, ast.Name)
                and node.value.id in core_aliases
            ):
                wrong.append(f"{path.relative_to(REPO)}:{node.lineno} reads {node.value.id}.{node.attr}")
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("path", [p for p in sources() if p.name != "__init__.py"], ids=lambda p: p.name)
def test_every_module_belongs_to_a_layer(path):
    layer(module_name(path)[0])


@pytest.mark.parametrize(
    "module", ["haptic_click", "haptic_click.cli", "haptic_click.data", "haptic_click.store.fileio", "haptic_click.sim"]
)
def test_the_light_entry_points_load_no_torch(module):
    """``import haptic_click`` and the command line start at once: torch loads only when a model is needed."""
    import subprocess
    import sys

    code = f"import sys, {module}; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False", f"importing {module} loads torch"
