"""The package's shape, read from its source with ``ast`` (nothing is imported).

What is counted:

- an import is any ``import quadmfc.x`` or ``from quadmfc.x import y`` (relative ones
  resolved) in a module of the package; ``from quadmfc.x import y`` is an import of the
  module ``quadmfc.x.y`` when that is a module, else of ``quadmfc.x``. Importing a submodule
  also runs its parents' ``__init__``: that implicit edge is not counted (a package that
  re-exports its submodules would otherwise be a cycle with each of them);
- module-level imports are those executed when the module is imported (the module's body,
  ``if``/``try`` blocks included, ``if TYPE_CHECKING:`` blocks excluded); lazy imports are
  those inside a function, executed when it is called;
- (a) no module imports a name starting with ``_`` from another quadmfc module (dunders such
  as ``__version__`` are public);
- (b) no cycle among module-level imports, and none either when lazy imports are counted too
  (a lazy cycle still ties two modules into one: neither can be understood, tested or moved
  alone);
- (c) no module above 400 lines unless its docstring says why, in a sentence starting
  ``Why above 400 lines:``.

Nothing is excused: the last breaches (the loop importing the contract checks that fly it,
and its length) went with the loop's own module and the quick contract's move into
:mod:`quadmfc.controllers.contract`.
"""

import ast
from pathlib import Path

import pytest

import quadmfc

ROOT = Path(quadmfc.__file__).parent
MAX_LINES = 400
WHY = f"Why above {MAX_LINES} lines:"


def _name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(module: str) -> list[tuple[ast.ImportFrom | ast.Import, bool]]:
    """Each import node of ``module`` and whether it is lazy (inside a function)."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    found = []

    def visit(node: ast.AST, lazy: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                continue
            if isinstance(child, ast.Import | ast.ImportFrom):
                found.append((child, lazy))
            visit(child, lazy or isinstance(
                child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda))

    visit(tree, False)
    return found


def _base(module: str, node: ast.ImportFrom) -> str | None:
    """The absolute module a ``from ... import`` reads from."""
    if not node.level:
        return node.module
    package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
    for _ in range(node.level - 1):
        package = package.rpartition(".")[0]
    return f"{package}.{node.module}" if node.module else package


def _edges(module: str) -> list[tuple[str, str, bool]]:
    """(imported module, name imported or '', lazy) for each quadmfc import of ``module``."""
    out = []
    for node, lazy in _imports(module):
        if isinstance(node, ast.Import):
            out += [(a.name, "", lazy) for a in node.names if a.name in MODULES]
            continue
        base = _base(module, node)
        if base not in MODULES:
            continue
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            out.append((sub, "", lazy) if sub in MODULES else (base, alias.name, lazy))
    return out


def test_modules_found():
    # the walk itself: a test that finds no module would pass on anything
    assert {"quadmfc", "quadmfc.flight.sim", "quadmfc.contracts", "quadmfc.cli",
            "quadmfc.cli.app"} <= set(MODULES)
    assert any(lazy for m in MODULES for *_, lazy in _edges(m))


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_private_import(module):
    private = [f"{target}.{name}" for target, name, _ in _edges(module)
               if target != module and name.startswith("_") and not name.startswith("__")]
    assert not private, f"{module} imports private names: {private}"


def _graph(lazy: bool) -> dict[str, list[str]]:
    """Each module -> the quadmfc modules it imports (lazily too if ``lazy``). With the lazy
    imports, a submodule's import of its own package (``quadmfc.world.forces.aero`` reading
    ``Wrench`` from ``quadmfc.world.forces``) is left out: the package has always run to its end
    before its submodule starts, unless it imports that submodule at module level, which the
    module-level graph, where that edge is kept, finds."""
    return {m: sorted({t for t, _, is_lazy in _edges(m) if t != m and (lazy or not is_lazy)
                       and not (lazy and m.startswith(t + "."))})
            for m in MODULES}


def _cycle(graph: dict[str, list[str]]) -> list[str] | None:
    """A cycle of ``graph`` (module -> modules it imports) as a path, or None."""
    state: dict[str, int] = {}  # 1 on the path, 2 done
    path: list[str] = []

    def walk(m: str) -> list[str] | None:
        state[m] = 1
        path.append(m)
        for t in graph.get(m, ()):
            if state.get(t) == 1:
                return path[path.index(t):] + [t]
            if t not in state and (found := walk(t)):
                return found
        path.pop()
        state[m] = 2
        return None

    for m in graph:
        if m not in state and (found := walk(m)):
            return found
    return None


@pytest.mark.parametrize("lazy", [False, True], ids=["module-level", "with-lazy"])
def test_no_import_cycle(lazy):
    found = _cycle(_graph(lazy))
    assert found is None, "import cycle: " + " -> ".join(found)


def test_edges_of_a_made_up_module(tmp_path, monkeypatch):
    # the reader itself on known source: a reader that sees nothing would pass every test
    path = tmp_path / "fake.py"
    path.write_text("from typing import TYPE_CHECKING\n"
                    "from quadmfc.flight.population import _hidden, per_flight\n"
                    "from .flight import sim\n"
                    "if TYPE_CHECKING:\n    from quadmfc import tune\n"
                    "def f():\n    import quadmfc.studies.sweep\n", encoding="utf-8")
    monkeypatch.setitem(MODULES, "quadmfc.fake", path)
    assert _edges("quadmfc.fake") == [("quadmfc.flight.population", "_hidden", False),
                                      ("quadmfc.flight.population", "per_flight", False),
                                      ("quadmfc.flight.sim", "", False), ("quadmfc.studies.sweep",
                                      "", True)]


@pytest.mark.parametrize(("graph", "expected"), [
    ({"a": ["b"], "b": ["c"], "c": []}, None),
    ({"a": ["b", "c"], "b": ["c"], "c": []}, None),  # a diamond is no cycle
    ({"a": ["b"], "b": ["c"], "c": ["a"]}, ["a", "b", "c", "a"]),
    ({"a": ["a2"], "a2": [], "b": ["b"]}, ["b", "b"]),
])
def test_cycle_finder(graph, expected):
    # the finder on made-up graphs, so that one that never finds a cycle cannot pass
    assert _cycle(graph) == expected


def _lines(module: str) -> int:
    return len(MODULES[module].read_text(encoding="utf-8").splitlines())


@pytest.mark.parametrize("module", sorted(MODULES))
def test_long_module_says_why(module):
    if _lines(module) <= MAX_LINES:
        return
    doc = ast.get_docstring(ast.parse(MODULES[module].read_text(encoding="utf-8"))) or ""
    assert WHY in doc, (f"{module} has {_lines(module)} lines, more than {MAX_LINES}, and its "
                        f"docstring does not say why (a sentence starting {WHY!r})")


@pytest.mark.parametrize(("physics", "attitude", "position"), [(1000, 500, 100), (400, 200, 50)])
def test_periods_named_for_their_loop(physics, attitude, position):
    from quadmfc.contracts import Setup
    from quadmfc.scenario import Rates

    r = Rates(physics, attitude, position)
    assert (r.physics_dt, r.attitude_dt, r.position_dt) == (1 / physics, 1 / attitude,
                                                            1 / position)
    # the older names: ctrl_dt was always the attitude period, pos_dt the position one
    assert (r.sim_dt, r.ctrl_dt, r.pos_dt) == (r.physics_dt, r.attitude_dt, r.position_dt)
    setup = Setup(n=1, dt=r.position_dt, attitude_dt=r.attitude_dt, nominal_mass_kg=1.0,
                  inertia_kgm2=(1.0, 1.0, 1.0), tilt_max_rad=0.5, thrust_max_n=20.0)
    assert setup.position_dt == setup.dt == 1 / position


def test_contracts_reexported():
    from quadmfc import contracts, controllers

    for name in ("Measurement", "Reference", "Command", "Setup", "AttitudeLoop",
                 "PositionController"):
        assert getattr(controllers, name) is getattr(contracts, name)
    # the contracts are the bottom layer: they import nothing of quadmfc
    assert not _edges("quadmfc.contracts")


# every public name of the single-module quadmfc/sweep.py, before it became a package
SWEEP_NAMES = (
    "Axis", "BASELINE_BYTES", "BackendFailed", "Chunk", "DEFAULT_MEMORY_BYTES",
    "DEFAULT_SAMPLES", "DISTRIBUTIONS", "Definition", "Flight", "LOCK_NAME", "Loader", "Lock",
    "MAX_CHUNK", "MAX_FLIGHTS", "MAX_POINTS", "PARTS_SUFFIX", "RAY_CONNECT_TIMEOUT_S",
    "batch_bytes", "check_size", "chunks", "connect_ray", "controller_files", "finish",
    "flight_budget", "fly_chunk", "from_table", "iter_flights", "join", "parse_grid",
    "parse_random", "pending", "plan", "plan_chunks", "points", "prepare", "random_streams",
    "rechunk", "replicates", "resident_bytes", "run", "run_local", "run_ray", "size", "stats",
    "summary", "sweep_id", "whole", "worst")


@pytest.mark.parametrize("name", SWEEP_NAMES)
def test_sweep_package_keeps_the_module_names(name):
    from quadmfc.studies import sweep

    value = getattr(sweep, name)
    # a function is the function, not a submodule shadowing it
    assert not isinstance(value, type(sweep)), f"sweep.{name} is a module"
    assert name in sweep.__all__
