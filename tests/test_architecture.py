"""The package's layering and lint rules, checked on the source tree (docs/architecture.md)."""

import ast
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "warp_percussion"

LAYERS = [
    ("core",),
    ("kernels",),
    ("bodies", "score"),
    ("sim", "sound"),
    ("gestures", "mocap"),
    ("performance",),
    ("pipeline",),
    ("outputs",),
    ("cli", "live"),
]
"""Bottom to top; a module imports only from its own layer or those below. Within one layer, the
pairs in INDEPENDENT never import each other."""
INDEPENDENT = {("sim", "sound"), ("sound", "sim")}
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}
def _sources():
    for path in sorted((ROOT / PACKAGE).rglob("*.py")):
        yield path, (PACKAGE,) + path.relative_to(ROOT / PACKAGE).with_suffix("").parts
    for path in sorted((ROOT / "kernels").rglob("*.py")):
        yield path, (PACKAGE, "kernels") + path.relative_to(ROOT / "kernels").with_suffix("").parts


def _imports(path, module):
    """(target module parts, line, inside a function) of every import in a file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module[:-1]  # a module's package, or for an __init__ the package itself
    functions = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
                 for n in ast.walk(f) if n is not f}
    for node in ast.walk(tree):
        nested = id(node) in functions
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield tuple(alias.name.split(".")), node.lineno, nested
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                target = base + tuple(node.module.split(".")) if node.module else base
            else:
                target = tuple(node.module.split("."))
            if node.module is None:  # from . import x: each name is a module
                for alias in node.names:
                    yield target + (alias.name,), node.lineno, nested
            else:
                yield target, node.lineno, nested


def _layer(parts):
    return parts[1] if len(parts) > 1 and parts[0] == PACKAGE and parts[1] in RANK else None


def test_layers_import_only_downwards():
    """No module imports from a layer above its own, or from an independent sibling."""
    wrong = []
    for path, module in _sources():
        own = _layer(module)
        if own is None:
            continue
        for target, line, _ in _imports(path, module):
            other = _layer(target)
            if other is None:
                continue
            if RANK[other] > RANK[own] or (own, other) in INDEPENDENT:
                wrong.append(f"{path.relative_to(ROOT)}:{line}: {own} imports {'.'.join(target)} ({other})")
    assert not wrong, "\n".join(wrong)


def test_no_function_level_imports_of_own_modules():
    """Imports of the package's own modules sit at the top of a file (only heavy or optional
    third-party packages are imported inside functions), so the import graph above is the whole one."""
    wrong = []
    for path, module in _sources():
        for target, line, nested in _imports(path, module):
            if nested and target[0] == PACKAGE:
                wrong.append(f"{path.relative_to(ROOT)}:{line}: imports {'.'.join(target)} inside a function")
    assert not wrong, "\n".join(wrong)


def test_kernels_use_warp_only():
    """``kernels/`` is device code: it imports Warp, NumPy, the standard library and ``core`` (the
    closed sets it shares with the host), never the rest of the host package."""
    allowed = {"warp", "numpy", "math", "functools", "typing", "dataclasses", "__future__", "hashlib", "json", "pathlib",
               "sys", "weakref"}
    wrong = []
    for path, module in _sources():
        if module[1] != "kernels":
            continue
        for target, line, _ in _imports(path, module):
            if target[0] == PACKAGE and _layer(target) not in ("kernels", "core") or target[0] not in allowed | {PACKAGE}:
                wrong.append(f"{path.relative_to(ROOT)}:{line}: imports {'.'.join(target)}")
    assert not wrong, "\n".join(wrong)


def test_source_tree_imports_without_install(tmp_path):
    """``python -c "import warp_percussion.kernels"`` works from the repository root whether or not
    a copy is installed (kernels/ and scenarios/ sit beside the package there)."""
    code = ("import warp_percussion.kernels.step, warp_percussion.scenarios, warp_percussion;"
            "print(warp_percussion.kernels.step.__file__)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert Path(out.stdout.strip()).resolve().is_relative_to(ROOT)


def test_ruff_is_clean():
    """``ruff check`` with the project's rule set (pyproject.toml) finds nothing."""
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "."], cwd=ROOT, capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_code_cites_only_the_projects_own_docs():
    """Every design document the code cites (``docs/NAME.md``) is in the repository, and nothing
    cites a document outside it (the old ``DESIGN §`` references)."""
    cited, outside = set(), []
    for path, _ in _sources():
        text = path.read_text()
        cited.update(re.findall(r"docs/([\w-]+\.md)", text))
        outside += [f"{path.relative_to(ROOT)}: {m}" for m in re.findall(r"DESIGN ?§?\d*", text)]
    assert not outside, outside
    assert cited and all((ROOT / "docs" / name).is_file() for name in cited), cited


def test_every_test_says_what_it_proves():
    """Each test function has a docstring (one line saying what it proves)."""
    bare = []
    for path in sorted((ROOT / "tests").rglob("test_*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test_") and not ast.get_docstring(node):
                bare.append(f"{path.relative_to(ROOT)}::{node.name}")
    assert not bare, bare


def test_every_planted_bug_of_the_mutation_check_still_finds_its_code():
    """Each mutant of benchmarks/mutants.py replaces a piece of source text that occurs exactly once, and names
    tests that exist: code moved under a mutant would otherwise only show when someone runs the check."""
    spec = importlib.util.spec_from_file_location("mutants", ROOT / "benchmarks" / "mutants.py")
    mutants = sys.modules["mutants"] = importlib.util.module_from_spec(spec)  # its dataclass looks itself up
    try:
        spec.loader.exec_module(mutants)
    finally:
        del sys.modules["mutants"]
    for mutant in mutants.MUTANTS:
        assert (ROOT / mutant.path).read_text().count(mutant.old) == 1, mutant.name
        assert (ROOT / mutant.tests[0]).is_file(), mutant.name
