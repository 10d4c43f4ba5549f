"""The package's layout: every import points downwards in one written order, and no two modules import each other.

The order is written once, below: a part may import itself and the parts listed before it, never one after it.
A part is a subpackage of `mpc_mass` or one of its top-level modules. Every import counts, also the ones inside a
function (an import deferred to keep the command line fast is still a dependency), except those under
`if TYPE_CHECKING:` (annotations only: nothing runs them).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import mpc_mass

PACKAGE = Path(mpc_mass.__file__).resolve().parent
LAYERS: tuple[tuple[str, ...], ...] = (
    ("shipped", "tables"),
    ("model",),
    ("human",),
    ("safety",),
    ("control",),
    ("ocp",),
    ("posture", "formulations"),
    ("episode",),
    ("plots",),
    ("sweep",),
    ("bounds",),
    ("estimate",),
    ("compare", "bench"),
    ("compare_cli", "bench_cli", "paper", "viewer"),
    ("cli",),
)
RANK = {part: i for i, layer in enumerate(LAYERS) for part in layer}
MAX_TOP_LEVEL_MODULES = 8
MAX_LINES = 500


def module_name(path: Path, package: Path = PACKAGE) -> str:
    """Return the dotted name of a source file below the package folder."""
    rel = path.relative_to(package.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def imported_modules(path: Path, package: Path = PACKAGE) -> set[str]:
    """Return the `mpc_mass` modules a source file imports (from-imports of a module's names count as the module)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    here = module_name(path, package)
    out: set[str] = set()
    for node in _runtime_nodes(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "mpc_mass"}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: resolve against this module's package
                pkg = here.split(".") if path.name == "__init__.py" else here.split(".")[:-1]
                base = ".".join(pkg[: len(pkg) - node.level + 1] + ([base] if base else []))
            if base.split(".")[0] != "mpc_mass":
                continue
            for alias in node.names:  # `from mpc_mass.x import y`: y may be a module of its own
                candidate = f"{base}.{alias.name}"
                out.add(candidate if (package.parent / candidate.replace(".", "/")).with_suffix(".py").is_file()
                        or (package.parent / candidate.replace(".", "/")).is_dir() else base)
    out.discard(here)
    return out


def _runtime_nodes(tree: ast.AST):
    """Yield the nodes of a tree outside `if TYPE_CHECKING:` blocks."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and isinstance(child.test, ast.Name) and child.test.id == "TYPE_CHECKING":
                stack.extend(child.orelse)
                continue
            stack.append(child)


def part_of(module: str) -> str | None:
    """Return the part (first component below mpc_mass) of a dotted module name; None for the package itself."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def sources(package: Path = PACKAGE) -> list[Path]:
    """Return the package's Python source files."""
    return sorted(p for p in package.rglob("*.py") if "__pycache__" not in p.parts)


def upward_imports(package: Path = PACKAGE) -> list[str]:
    """Return 'importer -> imported' for every import of a later part than the importer's (or of an unlisted one)."""
    problems = []
    for path in sources(package):
        here = module_name(path, package)
        mine = part_of(here)
        if mine is None:
            continue  # mpc_mass/__init__.py: the public names, checked by its own import below
        for other in sorted(imported_modules(path, package)):
            theirs = part_of(other)
            if theirs is None:
                continue
            if mine not in RANK or theirs not in RANK:
                problems.append(f"{here} -> {other}: part not listed in LAYERS")
            elif RANK[theirs] > RANK[mine]:
                problems.append(f"{here} -> {other}: {mine} may not import {theirs}, listed after it")
    return problems


def import_cycles(package: Path = PACKAGE) -> list[list[str]]:
    """Return the cycles of the module import graph (each as the list of its modules), by Tarjan's algorithm."""
    graph = {module_name(p, package): imported_modules(p, package) for p in sources(package)}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            # a package's __init__ importing its own submodules is no cycle unless a submodule imports it back
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def test_every_part_is_listed_once():
    listed = [p for layer in LAYERS for p in layer]
    assert len(listed) == len(set(listed))
    present = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir()
               if (p.suffix == ".py" and p.stem != "__init__") or (p.is_dir() and (p / "__init__.py").is_file())}
    assert present == set(listed), f"unlisted: {sorted(present - set(listed))}, gone: {sorted(set(listed) - present)}"


def test_imports_point_downwards():
    assert upward_imports() == []


def test_no_import_cycles():
    assert import_cycles() == []


def test_top_level_is_small_and_modules_are_short():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(top) <= MAX_TOP_LEVEL_MODULES, top
    long = {str(p.relative_to(PACKAGE)): n for p in sources() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert long == {}


def _write(root: Path, files: dict[str, str]) -> Path:
    package = root / "mpc_mass"
    for name, text in files.items():
        path = package / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return package


@pytest.mark.parametrize("code", ["from mpc_mass.episode.simulate import run_episode",
                                  "import mpc_mass.compare",
                                  "def f():\n    from mpc_mass.paper import build\n"])
def test_an_upward_import_is_found(tmp_path, code):
    """A hand-made package whose model imports a later part (at module level or inside a function) is flagged."""
    package = _write(tmp_path, {"__init__.py": "", "model/__init__.py": "", "model/robots.py": code + "\n",
                                "episode/__init__.py": "", "episode/simulate.py": "run_episode = 1\n",
                                "compare.py": "", "paper/__init__.py": "", "paper/build.py": ""})
    found = upward_imports(package)
    assert len(found) == 1 and found[0].startswith("mpc_mass.model.robots -> mpc_mass.")


def test_a_cycle_is_found(tmp_path):
    package = _write(tmp_path, {"__init__.py": "", "human/__init__.py": "",
                                "human/body.py": "from mpc_mass.human.skeleton import Skeleton\n",
                                "human/skeleton.py": "def f():\n    from mpc_mass.human import body\n"})
    assert import_cycles(package) == [["mpc_mass.human.body", "mpc_mass.human.skeleton"]]
