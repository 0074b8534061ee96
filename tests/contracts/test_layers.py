"""The import graph against the layer sketch of docs/architecture.md: no upward import, no circle."""

from __future__ import annotations

import ast
import re
import shutil
from pathlib import Path

from problems import ROOT

PACKAGE = ROOT / "cyclic_arm"


def layers(doc: Path = ROOT / "docs" / "architecture.md") -> dict[str, int]:
    """Room -> floor (0 = ground) from the ```layers block, top floor first."""
    block = re.search(r"```layers\n(.*?)```", doc.read_text(), re.S)
    assert block, "docs/architecture.md has no ```layers block"
    rows = [line.split() for line in block.group(1).strip().splitlines()]
    return {room: len(rows) - 1 - i for i, row in enumerate(rows) for room in row}


def _module(path: Path, package: Path) -> str:
    parts = list(path.relative_to(package.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(package: Path = PACKAGE) -> set[tuple[str, str]]:
    """(importer, imported) module pairs inside the package, lazy imports included."""
    name = package.name
    known = {_module(p, package) for p in package.rglob("*.py")}
    out = set()
    for path in package.rglob("*.py"):
        mod = _module(path, package)
        base = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.ImportFrom):
                head = ".".join(base[: len(base) - node.level + 1] + ([node.module] if node.module else [])) \
                    if node.level else (node.module or "")
                targets = [head] + [f"{head}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            for t in targets:
                if t.split(".")[0] == name and t in known and t != mod:
                    out.add((mod, t))
    return out


def room(mod: str) -> str | None:
    """The room of a module: its subpackage, or the root module's own name (None: the façade)."""
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else None


def upward(package: Path = PACKAGE, floors: dict[str, int] | None = None) -> list[str]:
    """Every import of a room on the importer's floor or above (façade and same room allowed)."""
    floors = floors if floors is not None else layers()
    bad = []
    for a, b in sorted(imports(package)):
        ra, rb = room(a), room(b)
        if ra is None or rb is None or ra == rb:
            continue
        if floors[rb] >= floors[ra]:
            bad.append(f"{a} (floor {floors[ra]}) imports {b} (floor {floors[rb]})")
    return bad


def circles(package: Path = PACKAGE) -> list[list[str]]:
    """Import circles between modules (each reported once, from its smallest module)."""
    graph: dict[str, set[str]] = {}
    for a, b in imports(package):
        if not b.startswith(a + ".") and not a.startswith(b + "."):  # a package and its own modules
            graph.setdefault(a, set()).add(b)
    found, seen = [], set()

    def visit(node: str, path: list[str]) -> None:
        for nxt in sorted(graph.get(node, ())):
            if nxt == path[0]:
                cyc = frozenset(path)
                if cyc not in seen:
                    seen.add(cyc)
                    found.append([*path, nxt])
            elif nxt not in path and nxt > path[0]:
                visit(nxt, [*path, nxt])

    for start in sorted(graph):
        visit(start, [start])
    return found


def test_every_room_is_on_a_floor():
    floors = layers()
    rooms = {room(m) for a, b in imports() for m in (a, b)} - {None}
    assert rooms <= set(floors), f"rooms missing from docs/architecture.md: {sorted(rooms - set(floors))}"


def test_no_module_imports_a_layer_above_its_own():
    assert upward() == []


def test_no_import_circle():
    assert circles() == []


def test_at_most_ten_modules_at_the_package_root():
    root_modules = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(root_modules) <= 10, root_modules


def test_the_check_fails_on_an_upward_import_and_a_circle(tmp_path):
    """The checks can fail: a copy of the package with a low room importing the CLI."""
    copy = tmp_path / "cyclic_arm"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    with (copy / "slow" / "model.py").open("a") as fh:
        fh.write("\n\ndef _late():\n    from ..cli import app  # noqa: F401\n")
    bad = upward(copy)
    assert bad == ["cyclic_arm.slow.model (floor 4) imports cyclic_arm.cli (floor 12)",
                   "cyclic_arm.slow.model (floor 4) imports cyclic_arm.cli.app (floor 12)"]
    with (copy / "errors.py").open("a") as fh:
        fh.write("\nfrom . import io  # noqa: E402,F401\n")
    with (copy / "io.py").open("a") as fh:
        fh.write("\nfrom . import errors  # noqa: E402,F401\n")
    assert ["cyclic_arm.errors", "cyclic_arm.io", "cyclic_arm.errors"] in circles(copy)
