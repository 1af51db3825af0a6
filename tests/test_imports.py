"""The rooms' dependencies, read from the source: the library never imports the application.

- ``dynamics/``, ``ocp/`` and ``studies/`` import nothing from ``scenarios``;
- ``dynamics/`` imports nothing from ``ocp`` or ``studies``;
- no command module (``scenarios/cli_*.py``, ``reproduce.py``) imports another one, and
  the imports among the ``scenarios`` modules have no cycle;
- outside the layout declarations (``ocp/layouts/``), nothing in ``ocp/``, ``scenarios/``
  or ``studies/`` asks which layout it has.
"""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ROOMS = ("dynamics", "ocp", "closedloop", "studies", "scenarios")


def _module(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return "atvsteer." + ".".join(parts)


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports (anywhere in it, also inside functions), absolute."""
    tree = ast.parse(path.read_text())
    mod = _module(path)
    package = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            out.add(name)
            out.update(f"{name}.{a.name}" for a in node.names)
    return out


def _files(room: str):
    return sorted((ROOT / room).rglob("*.py"))


@pytest.mark.parametrize("room,forbidden", [
    ("dynamics", ("atvsteer.ocp", "atvsteer.closedloop", "atvsteer.studies",
                  "atvsteer.scenarios")),
    ("ocp", ("atvsteer.closedloop", "atvsteer.studies", "atvsteer.scenarios")),
    ("closedloop", ("atvsteer.studies", "atvsteer.scenarios")),
    ("studies", ("atvsteer.scenarios",)),
])
def test_library_rooms_do_not_import_the_application(room, forbidden):
    bad = [(p.name, m) for p in _files(room) for m in _imports(p)
           if m.startswith(forbidden)]
    assert not bad, bad


def test_no_command_module_imports_another():
    commands = {p.stem for p in _files("scenarios") if p.stem.startswith("cli_")}
    commands.add("reproduce")
    for p in _files("scenarios"):
        if p.stem == "cli":  # the dispatcher imports each command
            continue
        bad = {m.split(".")[2] for m in _imports(p)
               if m.startswith("atvsteer.scenarios.") and m.split(".")[2] in commands
               and m.split(".")[2] != p.stem}
        assert not bad, (p.name, bad)


def _no_cycle(graph: dict) -> None:
    """Raise naming the first import cycle of ``graph`` (module -> modules it imports)."""
    state = {}

    def visit(n, stack):
        state[n] = "open"
        for m in graph[n]:
            if state.get(m) == "open":
                raise AssertionError(f"import cycle: {' -> '.join([*stack, n, m])}")
            if m not in state:
                visit(m, [*stack, n])
        state[n] = "done"

    for n in graph:
        if n not in state:
            visit(n, [])


def test_no_import_cycle_among_the_scenarios_modules():
    mods = {p.stem: p for p in _files("scenarios") if p.stem != "__init__"}
    _no_cycle({name: {m.split(".")[2] for m in _imports(p)
                      if m.startswith("atvsteer.scenarios.") and m.split(".")[2] in mods}
               for name, p in mods.items()})


@pytest.mark.parametrize("room", ["dynamics", "ocp", "closedloop", "studies"])
def test_no_import_cycle_among_a_library_rooms_modules(room):
    """Imports anywhere in a module count (inside functions, under TYPE_CHECKING)."""
    mods = {_module(p): p for p in _files(room) if p.name != "__init__.py"}
    _no_cycle({name: {m for m in _imports(p) if m in mods and m != name}
               for name, p in mods.items()})


def _declares_structures(path) -> bool:
    """The registry of structures and the OCP's layout declarations: where names live."""
    rel = path.relative_to(ROOT)
    return rel.as_posix() == "dynamics/structure.py" or "layouts" in rel.parts


def test_no_library_code_compares_a_layout_name():
    """The syntax tree of every room: no comparison with a registered structure's name.

    ``x == "articulated"``, ``"coupled" in rows``, ``layout in ("single", ...)``: a
    structure is asked what it is made of (:mod:`atvsteer.dynamics.structure`); the
    paper's claim names its layout once (``ocp.compare.CLAIMED_WINNER``).
    """
    import ast

    from atvsteer.dynamics.structure import STRUCTURES

    names = set(STRUCTURES)
    hits = []
    for room in ("dynamics", "ocp", "closedloop", "studies", "scenarios"):
        for p in _files(room):
            if _declares_structures(p):
                continue
            for node in ast.walk(ast.parse(p.read_text())):
                if not isinstance(node, ast.Compare):
                    continue
                consts = set()
                for side in (node.left, *node.comparators):
                    elts = side.elts if isinstance(side, (ast.Tuple, ast.List, ast.Set)) \
                        else [side]
                    consts |= {e.value for e in elts if isinstance(e, ast.Constant)
                               and isinstance(e.value, str)}
                if consts & names:
                    hits.append(f"{p.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")
    assert not hits, hits


def test_nothing_outside_the_layout_declarations_asks_for_the_layout():
    pattern = re.compile(r"layout ==|layout !=|\.layout in\b")
    hits = []
    for room in ("dynamics", "ocp", "closedloop", "scenarios", "studies"):
        for p in _files(room):
            if _declares_structures(p):
                continue
            for k, line in enumerate(p.read_text().splitlines(), 1):
                if pattern.search(line):
                    hits.append(f"{p.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not hits, hits


def test_the_layout_is_probed_by_no_name():
    """No ``"dv" in ...`` or ``"u_steer_rate" in ...`` probe of which names exist."""
    pattern = re.compile(r'"(dv|dv_rate|steer_rate|u_steer_rate|u_dv_rate)" (not )?in ')
    hits = [f"{p.relative_to(ROOT)}:{k}" for room in ("ocp", "closedloop", "scenarios", "studies")
            for p in _files(room) if "layouts" not in p.relative_to(ROOT).parts
            for k, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]
    assert not hits, hits


def test_every_benchmark_imports(monkeypatch):
    """A benchmark whose imports broke (a renamed library name) fails here, not at run time.

    Importing a benchmark runs none of it (each runs under ``__main__`` only). Each is
    imported as Python runs it, with its folder first on the path (a benchmark may use
    a sibling's helpers: ``bench_peer_mpc`` writes the model as ``bench_peer`` does).
    """
    import importlib.util
    from pathlib import Path

    bench = Path(__file__).resolve().parents[1] / "benchmarks"
    monkeypatch.syspath_prepend(str(bench))
    files = sorted(bench.glob("bench_*.py"))
    assert files
    for f in files:
        spec = importlib.util.spec_from_file_location(f"bench_{f.stem}", f)
        spec.loader.exec_module(importlib.util.module_from_spec(spec))
