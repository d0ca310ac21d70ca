"""The wheel's dependencies are exactly what the running lab imports.

Every distribution imported at module level anywhere in lab/ must be a runtime dependency in
pyproject.toml (else an installed lab fails to import), every runtime dependency must be
imported by lab/ (else `pip install` pulls something the lab does not use), and the extras'
packages may only be imported inside a function, where the feature that needs them runs.
`.ci/wheel-check` installs the built wheel and checks the same from the outside.
"""

from __future__ import annotations

import ast
import importlib.metadata
import re
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]


def _dist(requirement: str) -> str:
    """The normalised distribution name of a requirement string."""
    name = re.match(r"[A-Za-z0-9._-]+", requirement).group(0)
    return re.sub(r"[-_.]+", "-", name).lower()


def _feature_dists(requirement: str) -> set[str]:
    """What an extra's requirement adds: the distribution, or for an extra of a runtime
    dependency (gymnasium[mujoco]) the distributions its extra names (mujoco)."""
    inside = re.search(r"\[(.*)\]", requirement)
    return {_dist(x) for x in inside.group(1).split(",")} if inside else {_dist(requirement)}


# Modules that are an optional feature as a whole: nothing in lab/ imports them, a user does
# (`from lab.sb3 import NavSB3VecEnv` needs the [sb3] extra), so their imports count as lazy.
FEATURE_MODULES = {"sb3.py": "lab.sb3"}


def _imports() -> tuple[set[str], set[str]]:
    """Top-level modules lab/ imports: (at module level, inside functions)."""
    top, lazy = set(), set()
    for path in (REPO / "lab").rglob("*.py"):
        if path.relative_to(REPO / "lab").as_posix() in FEATURE_MODULES:
            lazy.update(_module_imports(ast.parse(path.read_text())))
            continue
        tree = ast.parse(path.read_text())
        nested = {
            id(n)
            for f in ast.walk(tree)
            if isinstance(f, ast.FunctionDef | ast.AsyncFunctionDef)
            for n in ast.walk(f)
        }
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            (lazy if id(node) in nested else top).update(n.split(".")[0] for n in names)
    return top, lazy


def _module_imports(tree: ast.AST) -> set[str]:
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_feature_modules_are_imported_by_no_other_lab_module() -> None:
    for path in (REPO / "lab").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = {node.module}
            else:
                continue
            assert not names & set(FEATURE_MODULES.values()), f"{path} imports a feature module"


def _distributions(modules: set[str]) -> set[str]:
    """The third-party distributions providing ``modules`` (stdlib and lab itself left out)."""
    providers = importlib.metadata.packages_distributions()
    found = set()
    for module in modules - set(sys.stdlib_module_names) - {"lab", "__future__"}:
        assert module in providers, f"lab imports {module}, which no installed package provides"
        found.update(_dist(d) for d in providers[module])
    return found


def test_runtime_dependencies_are_what_lab_imports() -> None:
    top, lazy = _imports()
    runtime = {_dist(r) for r in PROJECT["dependencies"]}
    imported_top = _distributions(top)
    assert imported_top <= runtime, f"imported but not dependencies: {imported_top - runtime}"
    unused = runtime - imported_top - _distributions(lazy)
    assert not unused, f"dependencies lab never imports: {unused}"


def test_extras_are_imported_only_where_their_feature_runs() -> None:
    top, _lazy = _imports()
    extras = PROJECT["optional-dependencies"]
    feature_only = {
        d for name, reqs in extras.items() if name != "dev" for r in reqs for d in _feature_dists(r)
    }
    assert not feature_only & {_dist(r) for r in PROJECT["dependencies"]}
    assert not _distributions(top) & feature_only, "an extra imported at module level"
    assert {"onnx", "sb3", "cmaes", "postgres", "mujoco"} <= set(extras)
    assert f"mapless-lab[{','.join(sorted(set(extras) - {'dev'}))}]" in extras["dev"]


def test_the_metadata_is_complete() -> None:
    assert PROJECT["license"] == "MIT" and (REPO / PROJECT["license-files"][0]).is_file()
    assert PROJECT["requires-python"] == ">=3.11"
    classifiers = PROJECT["classifiers"]
    assert "Programming Language :: Python :: 3.11" in classifiers
    assert not [c for c in classifiers if c.startswith("License ::")]  # the SPDX field says it
    package_data = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert package_data["package-data"]["lab.policies"] == ["*.pt", "*.toml", "*.json"]
