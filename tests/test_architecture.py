"""The package's structure: the stage order of DESIGN.md, no import cycles, one name per method.

Imports are read with :mod:`ast`, including those inside functions (lazy imports).
``from package import name`` depends on the submodule ``package.name`` when there
is one, else on the package's ``__init__``; the implicit import of a module's
parent packages is not a dependency.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from pipeline import choices
from pipeline.models.half_car import DUMMY_MASS_DOFS, RIG_LABELS, WHOLE_CAR
from pipeline.registry import METHODS

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "pipeline"


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def _type_checking(node: ast.AST) -> bool:
    """An ``if TYPE_CHECKING:`` block: imports for annotations only, never run."""
    return isinstance(node, ast.If) and (
        (isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING")
        or (isinstance(node.test, ast.Attribute) and node.test.attr == "TYPE_CHECKING")
    )


def _runtime_nodes(tree: ast.AST):
    """Every node of ``tree`` except those inside ``if TYPE_CHECKING:`` blocks."""
    pending = [tree]
    while pending:
        node = pending.pop()
        yield node
        pending.extend(child for child in ast.iter_child_nodes(node) if not _type_checking(child))


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that ``path`` imports at run time, anywhere in its body
    (lazy imports in functions included; ``if TYPE_CHECKING:`` blocks excluded)."""
    found = set()
    for node in _runtime_nodes(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name in modules}
        elif isinstance(node, ast.ImportFrom) and node.module in modules:
            for alias in node.names:
                submodule = f"{node.module}.{alias.name}"
                found.add(submodule if submodule in modules else node.module)
    return found


def graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports."""
    modules = _modules()
    return {name: _imports(path, modules) - {name} for name, path in modules.items()}


def stages() -> list[tuple[str, list[str]]]:
    """The stage table of DESIGN.md: (stage name, module patterns), in order."""
    text = (ROOT / "DESIGN.md").read_text()
    table = re.search(r"<!-- stages: begin -->(.*?)<!-- stages: end -->", text, re.S)
    assert table, "DESIGN.md has no <!-- stages: begin --> ... <!-- stages: end --> table"
    rows = re.findall(r"^\| \d+\. (\S+) \| (.+) \|$", table.group(1), re.M)
    return [(name, re.findall(r"`([\w.*]+)`", cells)) for name, cells in rows]


def stage_of(module: str, table: list[tuple[str, list[str]]]) -> int:
    """Index of the stage of ``module`` (``pipeline.x.y`` matches ``x.y``, ``x.*``, ``x``)."""
    short = "pipeline" if module == "pipeline" else module.removeprefix("pipeline.")
    for index, (_, patterns) in enumerate(table):
        for pattern in patterns:
            if short == pattern or (pattern.endswith(".*") and short.startswith(pattern[:-1])):
                return index
    raise AssertionError(
        f"module {module} is in no stage of DESIGN.md's stage table; add it to the row of its stage"
    )


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected set of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for other in sorted(edges.get(node, ())):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(edges):
        if node not in index:
            visit(node)
    return sorted(found)


def violations(edges: dict[str, set[str]], table: list[tuple[str, list[str]]]) -> list[str]:
    """Imports of a later stage, as ``module (stage) -> imported (stage)``."""
    found = []
    for module, imported in sorted(edges.items()):
        mine = stage_of(module, table)
        for other in sorted(imported):
            theirs = stage_of(other, table)
            if theirs > mine:
                found.append(f"{module} ({table[mine][0]}) -> {other} ({table[theirs][0]})")
    return found


def test_the_checks_find_a_cycle_and_a_stage_violation():
    table = [("low", ["a"]), ("high", ["b", "c"])]
    edges = {
        "pipeline.a": {"pipeline.b"},
        "pipeline.b": {"pipeline.c"},
        "pipeline.c": {"pipeline.b"},
    }
    assert cycles(edges) == [["pipeline.b", "pipeline.c"]]
    assert violations(edges, table) == ["pipeline.a (low) -> pipeline.b (high)"]
    with pytest.raises(AssertionError, match="pipeline.d is in no stage"):
        stage_of("pipeline.d", table)


def test_lazy_imports_are_dependencies(tmp_path):
    source = tmp_path / "lazy.py"
    source.write_text("def f():\n    from pipeline.coupling import thresholds, couple\n")
    assert _imports(source, _modules()) == {"pipeline.coupling.thresholds", "pipeline.coupling"}


def test_imports_follow_the_stage_order_without_cycles():
    edges, table = graph(), stages()
    problems = [f"import cycle: {' <-> '.join(c)}" for c in cycles(edges)]
    problems += [f"import against the stage order: {v}" for v in violations(edges, table)]
    assert not problems, "\n".join(problems)


def _method_literals(
    path: Path, names: frozenset[str] = frozenset(m.name for m in METHODS)
) -> list[int]:
    """Lines of string constants equal to one of ``names`` (default: the coupling methods;
    docstrings and f-strings aside)."""
    tree = ast.parse(path.read_text())
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef))
        and node.body
        and isinstance(node.body[0], ast.Expr)
    }
    return [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and node.value in names and id(node) not in docstrings
    ]


def test_every_method_name_is_defined_once_in_the_registry():
    modules = _modules()
    found = {
        name: _method_literals(path)
        for name, path in modules.items()
        if name != "pipeline.registry"
    }
    spelled = {name: lines for name, lines in found.items() if lines}
    assert not spelled, (
        f"method names spelled outside pipeline.registry (use its "
        f"constants or functions): {spelled}"
    )
    assert _method_literals(modules["pipeline.registry"]), "the registry names them"


#: The paper's half-car: its model names and DoF labels, and the modules that may spell them
#: (the half-car's own, and the module tables that list it among the other kinds).
HALF_CAR_WORDS = frozenset(
    (
        *choices.HALF_CAR_MODULES,
        WHOLE_CAR,
        *RIG_LABELS,
        *(d for v in DUMMY_MASS_DOFS.values() for d in v),
    )
)
HALF_CAR_MODULES = (
    "pipeline.models.half_car",
    "pipeline.vpt.half_car",
    "pipeline.choices",
    "pipeline.modules",
)


def test_no_half_car_name_or_label_outside_the_half_car_modules():
    spelled = {
        name: lines
        for name, path in _modules().items()
        if name not in HALF_CAR_MODULES and (lines := _method_literals(path, HALF_CAR_WORDS))
    }
    assert not spelled, (
        "half-car model names or labels spelled in generic modules (use the constants of "
        f"pipeline.models.half_car): {spelled}"
    )


def test_no_module_is_over_500_lines():
    long = {
        name: n
        for name, path in _modules().items()
        if (n := len(path.read_text().splitlines())) > 500
    }
    assert not long, f"modules over 500 lines (split them by concept): {long}"


def _string_choices(tree: ast.AST) -> list[int]:
    """Lines where a ``Literal[...]`` or an argparse ``choices=`` is written out as
    string constants instead of taken from a table."""

    def strings(node: ast.AST) -> bool:
        items = node.elts if isinstance(node, ast.Tuple) else [node]
        return any(
            isinstance(item, ast.Constant)
            and isinstance(item.value, str)
            and not (
                isinstance(node, ast.Tuple)
                and item is node.elts[0]
                and any(isinstance(e, ast.Starred) for e in node.elts)
            )
            for item in items
        )

    found = [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Subscript)
        and isinstance(node.value, ast.Name)
        and node.value.id == "Literal"
        and strings(node.slice)
    ]
    found += [
        kw.value.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        for kw in node.keywords
        if kw.arg == "choices" and strings(kw.value)
    ]
    return found


@pytest.mark.parametrize(
    "module",
    ["pipeline.config_sections", "pipeline.config_sources", "pipeline.config", "pipeline.cli"],
)
def test_config_literals_and_cli_choices_come_from_their_tables(module):
    tree = ast.parse(_modules()[module].read_text())
    assert not _string_choices(tree), (
        f"{module}: option values written out as strings at lines {_string_choices(tree)}; "
        "take them from their table (pipeline.choices, pipeline.kinds, pipeline.timedata, "
        "pipeline.registry)"
    )


def test_the_check_finds_a_written_out_literal():
    tree = ast.parse(
        'x: Literal["a", "b"]\ny: Literal[choices.X]\n'
        'p.add_argument("--k", choices=("a", "b"))\n'
        'z: Literal[("auto", *choices.Y)]\n'
    )
    assert _string_choices(tree) == [1, 3]


def test_the_choice_tables_are_the_implementations():
    import typing

    from pipeline import choices
    from pipeline.analyses import ANALYSES
    from pipeline.config_models import MODEL_TYPES
    from pipeline.config_sections import ANALYSIS_SECTIONS
    from pipeline.models.half_car import MODULES
    from pipeline.models.matrices import EvaluationName
    from pipeline.modules import BUILDERS
    from pipeline.noise.models import MODEL_CLASSES
    from pipeline.plan_reference import REFERENCE_MODELS
    from pipeline.reference import SOLVERS
    from pipeline.semm import VARIANTS
    from pipeline.semm.truncation import RULES

    assert tuple(SOLVERS) == choices.REFERENCE_METHODS
    assert tuple(REFERENCE_MODELS) == choices.REFERENCE_MODELS
    assert tuple(MODULES) == choices.HALF_CAR_MODULES
    assert set(ANALYSES) == set(ANALYSIS_SECTIONS)  # every analysis is a config section
    # every model type is built by BUILDERS, or mixed with its measurement (SEMM)
    assert set(MODEL_TYPES) == set(BUILDERS) | {"semm"}
    assert tuple(MODEL_CLASSES) == choices.NOISE_MODELS
    assert typing.get_args(EvaluationName) == choices.MATRIX_EVALUATIONS
    assert VARIANTS == choices.SEMM_VARIANTS and set(RULES) == set(choices.SEMM_TRUNCATIONS)
