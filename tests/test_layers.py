"""The package's imports respect the layers of docs/architecture.md, and form no circle; the tree,
pyproject.toml and the README's layout table show the same layers.

Every `import` and `from ... import` of every module of the installed package is
read with ast, at module level and inside functions alike.
"""

from __future__ import annotations

import ast
import importlib.util
import re
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib


ROOT = Path(__file__).resolve().parents[1]
LAYERS_BLOCK = re.compile(r"<!-- layers: the test reads this block -->\n```\n(.*?)```", re.S)


def layer_table(text: str) -> list[tuple[str, list[tuple[str, str]]]]:
    """(layer, [(folder, package), ...]) from the bottom, as an architecture text's block lists them
    (top first, each entry `folder/:package`)."""
    block = LAYERS_BLOCK.search(text)
    assert block, "docs/architecture.md has no layers block"
    rows = []
    for line in block[1].strip().splitlines():
        name, *entries = line.split()
        rows.append((name, [tuple(entry.split(":")) for entry in entries]))
    return rows[::-1]


def architecture() -> str:
    return (ROOT / "docs" / "architecture.md").read_text()


def layers(text: str | None = None) -> list[list[str]]:
    """The packages of each layer, from the bottom."""
    return [[package for _, package in entries] for _, entries in layer_table(text or architecture())]


def package_of(module: str, order: list[list[str]]) -> tuple[int, str]:
    """(layer index, package) of a module: the longest package prefix that owns it."""
    best = None
    for level, packages in enumerate(order):
        for package in packages:
            if module == package or module.startswith(package + "."):
                if best is None or len(package) > len(best[1]):
                    best = (level, package)
    assert best is not None, module
    return best


def modules() -> dict[str, Path]:
    """Every module of the installed package, by dotted name (found on disk, not imported)."""
    found = {}
    for package in [p for level in layers() for p in level]:
        for base in importlib.util.find_spec(package).submodule_search_locations:
            for path in Path(base).rglob("*.py"):
                name = ".".join((package, *path.relative_to(base).with_suffix("").parts)).removesuffix(".__init__")
                found.setdefault(name, path)
    return found


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The package modules that `name` imports, wherever in the file the import stands."""
    out = set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            targets = [f"{base}.{alias.name}" for alias in node.names] + [base]
        else:
            continue
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                out.add(target)
    return out


def graph() -> dict[str, set[str]]:
    found = modules()
    return {name: imports(name, path, set(found)) for name, path in found.items()}


def test_the_layers_block_names_every_package():
    order = layers()
    assert [p for level in order for p in level][:2] == ["contractile", "contractile.reference_data"]
    for name in modules():
        package_of(name, order)


def violations(edges: dict[str, set[str]], order: list[list[str]]) -> list[str]:
    """Imports that climb a layer, or cross between two packages of one layer above the core."""
    bad = []
    for name, targets in edges.items():
        level, package = package_of(name, order)
        for target in targets:
            t_level, t_package = package_of(target, order)
            if t_level > level or (t_level == level and t_package != package and level > 0):
                bad.append(f"{name} imports {target}")
    return sorted(bad)


def cycles(edges: dict[str, set[str]]) -> list[str]:
    """Every import circle met by a depth-first walk, as `a -> b -> a`."""
    found, state = [], {}

    def visit(node, stack):
        state[node] = 1
        for target in sorted(edges.get(node, ())):
            if state.get(target) == 1:
                found.append(" -> ".join(stack[stack.index(target):] + [target]))
            elif state.get(target) is None:
                visit(target, stack + [target])
        state[node] = 2

    for node in sorted(edges):
        if node not in state:
            visit(node, [node])
    return found


def test_no_import_climbs_a_layer_or_crosses_between_the_models():
    assert violations(graph(), layers()) == []


def test_no_import_circle():
    assert cycles(graph()) == []


def test_the_checks_catch_a_climbing_import_and_a_circle():
    """The checks on a made-up graph: the FMU importing the application, a model importing the
    other model, and a circle of two modules."""
    order = layers()
    edges = {"contractile.fmu.build": {"contractile.app.cli"}, "contractile.reduced.run": {"contractile.fullfield.run"},
             "contractile.app.cli": {"contractile.app.sweep"}, "contractile.app.sweep": {"contractile.app.cli"},
             "contractile.law": {"contractile.params"}}
    assert violations(edges, order) == ["contractile.fmu.build imports contractile.app.cli",
                                        "contractile.reduced.run imports contractile.fullfield.run"]
    assert cycles(edges) == ["contractile.app.cli -> contractile.app.sweep -> contractile.app.cli"]


def tree_differences(table, package_dir: dict[str, str], readme: str) -> list[str]:
    """Where pyproject's package-dir or the README's layout table disagree with the layers block: each
    package installed from the folder the block names, each folder in the README's table in its layer."""
    out = []
    rows = {m[1]: m[2] for m in re.finditer(r"^\| `([^`]+)/` \| `[^`]+` \| ([^|]+?) \|", readme, re.M)}
    for layer, entries in table:
        for folder, package in entries:
            installed_from = package_dir.get(package, package.replace(".", "/"))
            if installed_from.rstrip("/") != folder.rstrip("/"):
                out.append(f"{package} is installed from {installed_from}/, the block says {folder}")
            in_readme = rows.get(folder.rstrip("/"))
            if in_readme is None or not in_readme.startswith(layer):
                out.append(f"the README's layout table puts {folder} in {in_readme!r}, the block in {layer!r}")
    return out


def package_dir() -> dict[str, str]:
    with open(ROOT / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["tool"]["setuptools"]["package-dir"]


def test_the_tree_pyproject_and_readme_show_the_layers_of_the_block():
    table = layer_table(architecture())
    assert tree_differences(table, package_dir(), (ROOT / "README.md").read_text()) == []
    for _, entries in table:
        for folder, _ in entries:
            assert (ROOT / folder).is_dir(), f"the layers block names {folder}, which the tree does not have"


def test_a_made_up_difference_between_the_doc_and_the_order_is_caught():
    """The control layer and the application swapped in a copy of the doc's block: pyproject and the
    README no longer agree with it, and the check says where."""
    text = architecture().replace("application  app/:contractile.app", "SWAP").replace(
        "control      control/:contractile.control", "application  control/:contractile.control").replace(
        "SWAP", "control      app/:contractile.app")
    found = tree_differences(layer_table(text), package_dir(), (ROOT / "README.md").read_text())
    assert found == ["the README's layout table puts control/ in 'control', the block in 'application'",
                     "the README's layout table puts system/ in 'control', the block in 'application'",
                     "the README's layout table puts app/ in 'application', the block in 'control'"], found
    moved = dict(package_dir(), **{"contractile.control": "contractile/control"})
    assert tree_differences(layer_table(architecture()), moved, (ROOT / "README.md").read_text()) == [
        "contractile.control is installed from contractile/control/, the block says control/"]


def lazy_import_table(text: str) -> set[str]:
    """The top-level modules docs/architecture.md allows inside a function."""
    after = text.split("<!-- lazy imports: the test reads this table -->\n", 1)[1].splitlines()
    rows = [row for row in after[:next(k for k, row in enumerate(after) if not row.startswith("|"))]][2:]
    return {name for row in rows for name in re.findall(r"`([\w.]+)`", row.split("|")[1])}


def function_level_imports(path: Path) -> list[tuple[int, str]]:
    """(line, top-level module) of every import inside a function of `path` (relative imports as '.')."""
    out = []
    for fn in ast.walk(ast.parse(path.read_text())):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, ast.Import):
                    out += [(node.lineno, alias.name.split(".")[0]) for alias in node.names]
                elif isinstance(node, ast.ImportFrom):
                    out.append((node.lineno, "." if node.level else node.module.split(".")[0]))
    return out


def misplaced_imports(paths: dict[str, Path], allowed: set[str]) -> list[str]:
    return sorted(f"{name}:{line} imports {module} inside a function" for name, path in paths.items()
                  for line, module in function_level_imports(path) if module not in allowed)


def test_imports_inside_functions_are_only_the_documented_optional_heavy_ones():
    allowed = lazy_import_table(architecture())
    assert {"matplotlib", "dask", "fmpy"} <= allowed
    assert misplaced_imports(modules(), allowed) == []


def test_the_import_check_catches_an_own_module_imported_inside_a_function(tmp_path):
    made_up = tmp_path / "made_up.py"
    made_up.write_text("import json\n\ndef f():\n    from contractile.scene import load_scene\n    import matplotlib\n"
                       "    return load_scene\n")
    assert misplaced_imports({"made_up": made_up}, lazy_import_table(architecture())) == [
        "made_up:4 imports contractile inside a function"]
