"""The package's shape: imports run one way (no circles), feedback/ sits below preferences/, and the
labelling app stays light and takes its stores from feedback/ (docs/design.md, section 13)."""

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "sb3_skip"


def module_imports() -> dict[str, set[str]]:
    """Every module of the package and the package modules it imports (top level or inside functions)."""
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path

    def resolve(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("sb3_skip"):
                targets = [resolve(f"{node.module}.{alias.name}") for alias in node.names]
            elif isinstance(node, ast.Import):
                targets = [resolve(alias.name) for alias in node.names if alias.name.startswith("sb3_skip")]
            else:
                continue
            graph[name].update(t for t in targets if t and t != name)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for other in graph.get(node, ()):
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

    for node in list(graph):
        if node not in index:
            visit(node)
    return found


def test_no_import_circles_among_modules_or_subpackages():
    graph = module_imports()
    assert cycles(graph) == []

    def package(name: str) -> str:
        return ".".join(name.split(".")[:2])

    packages: dict[str, set[str]] = {}
    for name, targets in graph.items():
        packages.setdefault(package(name), set()).update(package(t) for t in targets if package(t) != package(name))
    assert cycles(packages) == []


def test_the_cycle_check_finds_a_circle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_the_labelling_app_imports_no_torch():
    code = "import sys, sb3_skip.labelling, sb3_skip.labelling.app; print('torch' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "False"


def test_feedback_imports_neither_preferences_nor_torch():
    graph = module_imports()
    feedback = {name: targets for name, targets in graph.items() if name.startswith("sb3_skip.feedback")}
    assert feedback, "sb3_skip.feedback has no modules"
    upward = {name: sorted(t for t in targets if t.startswith("sb3_skip.preferences")) for name, targets in feedback.items()}
    assert {name: found for name, found in upward.items() if found} == {}
    modules = ", ".join(sorted(feedback))
    code = f"import sys, {modules}; print('torch' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "False"


def test_the_labelling_app_takes_its_stores_from_feedback():
    store_classes = {"SQLiteStore", "TrajectoryLabelStore", "PreferenceStore", "StateQueryStore"}
    found = []
    for path in (PACKAGE / "labelling").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("sb3_skip"):
                for alias in node.names:
                    if alias.name in store_classes or "store" in node.module.rpartition(".")[2]:
                        found.append((path.name, node.module, alias.name))
    assert found, "the labelling app imports no store"
    assert [f for f in found if not f[1].startswith("sb3_skip.feedback")] == []
