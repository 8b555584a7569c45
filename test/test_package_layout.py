"""The package's layout holds: no runtime import cycle, no module over 450 lines, pure core.

An import cycle here is one among the package's own modules through imports that run
(module- or function-level; ``if TYPE_CHECKING:`` blocks aside), where ``from pkg import
submodule`` is a dependency on the submodule, not on ``pkg``'s ``__init__``.
"""

from __future__ import annotations

import ast
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted([*ROOT.glob('adp_tracker/**/*.py'), *ROOT.glob('sim_node/*.py')])
MAX_LINES = 450


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


MODULES = {_module_name(p): p for p in SOURCES}


def _imports(name: str, path: Path) -> set[str]:
    """The package modules ``name`` imports at run time."""
    found: set[str] = set()
    is_package = path.name == '__init__.py'

    class Visitor(ast.NodeVisitor):
        def visit_If(self, node: ast.If) -> None:  # noqa: N802 (ast's naming)
            if 'TYPE_CHECKING' in ast.unparse(node.test):
                for child in node.orelse:
                    self.visit(child)
                return
            self.generic_visit(node)

        def visit_Import(self, node: ast.Import) -> None:  # noqa: N802
            found.update(alias.name for alias in node.names)

        def visit_ImportFrom(self, node: ast.ImportFrom) -> None:  # noqa: N802
            if node.level:
                base = name.split('.') if is_package else name.split('.')[:-1]
                base = base[:len(base) - node.level + 1]
                module = '.'.join([*base, *([node.module] if node.module else [])])
            else:
                module = node.module or ''
            subs = [f'{module}.{alias.name}' for alias in node.names]
            if not all(sub in MODULES for sub in subs):
                found.add(module)
            found.update(sub for sub in subs if sub in MODULES)

    Visitor().visit(ast.parse(path.read_text()))
    out = set()
    for dep in found:
        while dep and dep not in MODULES:
            dep = dep.rpartition('.')[0]
        if dep and dep != name:
            out.add(dep)
    return out


def import_cycles() -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    graph = {name: _imports(name, path) for name, path in MODULES.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph)))
    for v in graph:
        if v not in index:
            visit(v)
    return cycles


def test_no_runtime_import_cycle():
    assert import_cycles() == []


def test_the_check_finds_a_cycle(tmp_path, monkeypatch):
    a, b = tmp_path / 'a.py', tmp_path / 'b.py'
    a.write_text('def f():\n    from adp_tracker import b\n')
    b.write_text('from adp_tracker.a import f\n')
    monkeypatch.setitem(MODULES, 'adp_tracker.a', a)
    monkeypatch.setitem(MODULES, 'adp_tracker.b', b)
    assert ['adp_tracker.a', 'adp_tracker.b'] in import_cycles()


@pytest.mark.parametrize('path', SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_over_450_lines(path):
    assert len(path.read_text().splitlines()) <= MAX_LINES


def test_the_core_and_the_loop_import_no_ros():
    code = ('import sys\n'
            'import adp_tracker.core.loop, adp_tracker.core.governor, adp_tracker.runs.batch\n'
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_parser',"
            " 'nav_msgs', 'std_msgs', 'geometry_msgs'))\n"
            'assert not bad, bad\n')
    subprocess.run([sys.executable, '-c', code], check=True, cwd=ROOT)
