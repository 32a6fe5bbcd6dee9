"""The package's layers, from every import it makes: no import cycle (imports inside functions count,
``if TYPE_CHECKING:`` blocks do not), the controllers import nothing of the run loop, and nothing below
the command line imports it (cli -> studies -> library)."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# the run loop and what drives it: the controllers are below all of these
RUN_LOOP = ("gyromj.assembly", "gyromj.simulate", "gyromj.study", "gyromj.components", "gyromj.mcaplog",
            "gyromj.cli", "gyromj.tuning", "gyromj.sweep")  # fmt: skip
# the only modules outside gyromj.cli that may import it: the ways a user starts it
CLI_STARTERS = {"gyromj.__main__"}


def modules(root: Path, package: str = "gyromj") -> dict[str, Path]:
    """Every module of the package under root, by dotted name (a package by its __init__.py)."""
    out = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = path.relative_to(root).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _runtime_nodes(tree: ast.AST):
    """ast.walk, less the bodies of ``if TYPE_CHECKING:`` (their else branch runs, and is kept)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            todo.extend(node.orelse)
        else:
            todo.extend(ast.iter_child_nodes(node))


def imports(name: str, path: Path, known: dict[str, Path], package: str = "gyromj") -> set[str]:
    """The package's modules that this one imports, anywhere in it: ``import a.b`` and ``from a import b``
    name the module a.b when it is one, else a (whose __init__ then runs); relative imports resolved."""
    here = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def add(target: str, node: ast.AST) -> None:
        assert target in known, f"{name} (line {node.lineno}) imports {target}, which is no module of {package}"
        found.add(target)

    for node in _runtime_nodes(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == package or alias.name.startswith(package + "."):
                    add(alias.name, node)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")[: len(here.split(".")) - node.level + 1]
                assert base, f"{name} (line {node.lineno}): a relative import above the package"
                base = ".".join([*base, *([node.module] if node.module else [])])
            else:
                base = node.module or ""
            if base != package and not base.startswith(package + "."):
                continue
            for alias in node.names:
                add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base, node)
    found.discard(name)  # a module's import of a name of its own is no edge
    return found


def import_graph(root: Path, package: str = "gyromj") -> dict[str, set[str]]:
    known = modules(root, package)
    return {name: imports(name, path, known, package) for name, path in known.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through each edge that closes one (a depth-first search's back edges), each as the
    modules in import order, the first repeated at the end."""
    found, state, trail = [], {}, []

    def visit(name: str) -> None:
        state[name] = "open"
        trail.append(name)
        for child in sorted(graph[name]):
            if state.get(child) == "open":
                found.append([*trail[trail.index(child) :], child])
            elif child not in state:
                visit(child)
        trail.pop()
        state[name] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name)
    return found


def _closure(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for child in graph[todo.pop()] - seen:
            seen.add(child)
            todo.append(child)
    return seen


def _in(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_no_import_cycle_among_every_import():
    found = cycles(import_graph(REPO))
    assert not found, "import cycles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_the_controllers_import_nothing_of_the_run_loop():
    """Not directly, nor through the modules they import."""
    graph = import_graph(REPO)
    for name in graph:
        if name.startswith("gyromj.controllers"):
            reached = {m for m in _closure(graph, name) if _in(m, RUN_LOOP)}
            assert not reached, f"{name} imports {sorted(reached)} (directly or through what it imports)"


def test_nothing_below_the_command_line_imports_it_or_runs_it_by_name():
    """cli -> studies -> library: a study takes its arguments from the cli (add_arguments, run); it neither
    imports gyromj.cli nor names it in a string (a subprocess's code) — `python -m gyromj` is the program."""
    graph = import_graph(REPO)
    for name, path in modules(REPO).items():
        if _in(name, ("gyromj.cli",)) or name in CLI_STARTERS:
            continue
        up = {m for m in graph[name] if _in(m, ("gyromj.cli",))}
        assert not up, f"{name} imports the command line: {sorted(up)}"
        tree = ast.parse(path.read_text())
        prose = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Expr)}  # docstrings
        named = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Constant) and id(n) not in prose
                 and isinstance(n.value, str) and "gyromj.cli" in n.value]  # fmt: skip
        assert not named, f"{name} names gyromj.cli in a string (line {named[0]})"


def test_the_cycle_check_sees_imports_inside_functions_relative_and_from_package(tmp_path):
    """A planted cycle, three ways round: a function's ``from pkg import b`` (b a module), b's relative
    ``from . import c``, and c's ``import pkg.sub.d`` of a subpackage whose __init__ imports back a."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from pkg import b\n")
    (pkg / "b.py").write_text("from . import c\n")
    (pkg / "c.py").write_text("import pkg.sub.d\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "d.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import pkg.e\n"
                                      "from ..a import f\n")  # fmt: skip
    (pkg / "e.py").write_text("import pkg.sub.d\n")  # the TYPE_CHECKING import is no edge: no cycle via e
    graph = import_graph(tmp_path, "pkg")
    assert graph["pkg.a"] == {"pkg.b"} and graph["pkg.sub.d"] == {"pkg.a"} and graph["pkg.e"] == {"pkg.sub.d"}
    assert cycles(graph) == [["pkg.a", "pkg.b", "pkg.c", "pkg.sub.d", "pkg.a"]]
    (pkg / "a.py").write_text("def f():\n    pass\n")  # the plant removed
    assert cycles(import_graph(tmp_path, "pkg")) == []
