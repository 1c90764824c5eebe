"""The package's layering, checked on the source with ast (every import, also inside functions
and under ``if TYPE_CHECKING``): boards never import each other, the simulators use only the
boards' pure protocol modules, common/ imports no board, the node reaches boards only through
the registry, and no module imports another that imports it back (directly or round a cycle)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = 'snake_servo_driver'
ROOT = Path(__file__).resolve().parents[1] / PACKAGE

# The boards' pure modules (no I/O, no core): the one frame parser, table and model per board,
# shared by driver, simulator and review.
PURE = {f'{PACKAGE}.sc16a.protocol', f'{PACKAGE}.sc16a.calibration', f'{PACKAGE}.sc16a.motion',
        f'{PACKAGE}.dynamixel.table', f'{PACKAGE}.dynamixel.packet', f'{PACKAGE}.dynamixel.joint'}


def module_name(path: Path) -> str:
    """The dotted name of the module at ``path`` (a package is its __init__)."""
    parts = list(path.relative_to(ROOT.parent).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


MODULES = {module_name(p): p for p in sorted(ROOT.rglob('*.py'))}


def imports_of(name: str, tree: ast.AST) -> list[tuple[int, str]]:
    """(line, module) of every snake_servo_driver module ``tree`` imports, wherever the import is."""
    is_package = MODULES[name].name == '__init__.py'
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:   # relative: resolve against this module's package
                anchor = name.split('.') if is_package else name.split('.')[:-1]
                anchor = anchor[:len(anchor) - node.level + 1]
                base = '.'.join(anchor + ([base] if base else []))
            for a in node.names:
                sub = f'{base}.{a.name}'
                out.append((node.lineno, sub if sub in MODULES else base))
    return [(line, m) for line, m in out if m == PACKAGE or m.startswith(PACKAGE + '.')]


GRAPH = {name: imports_of(name, ast.parse(path.read_text(), str(path))) for name, path in MODULES.items()}


def _in(module: str, part: str) -> bool:
    """True if ``module`` is ``part`` (e.g. 'sc16a', 'node') of the package or inside it."""
    full = f'{PACKAGE}.{part}'
    return module == full or module.startswith(full + '.')


def _breaches(rule) -> list[str]:
    """'<file>:<line> imports <module>: <why>' for every import ``rule(importer, imported)`` refuses."""
    out = []
    for name, targets in GRAPH.items():
        for line, target in targets:
            why = rule(name, target)
            if why:
                out.append(f'{MODULES[name].relative_to(ROOT.parent)}:{line} imports {target}: {why}')
    return out


def test_the_rules_see_every_module_and_their_imports():
    # A rule over an empty or blind graph would pass whatever the code does.
    assert {f'{PACKAGE}.node', f'{PACKAGE}.sc16a.core', f'{PACKAGE}.dynamixel.core',
            f'{PACKAGE}.sim.replay', f'{PACKAGE}.common.interface'} <= set(GRAPH)
    assert f'{PACKAGE}.sc16a.protocol' in {m for _, m in GRAPH[f'{PACKAGE}.sc16a.core']}
    inside = ast.parse('def f():\n    if TYPE_CHECKING:\n        from snake_servo_driver.sc16a import core\n')
    assert imports_of(f'{PACKAGE}.node', inside) == [(3, f'{PACKAGE}.sc16a.core')]


def _board_rule(board: str, other: str):
    def rule(importer: str, imported: str) -> str:
        if not _in(importer, board):
            return ''
        if _in(imported, other):
            return f'{board}/ must not import {other}/ (boards are independent)'
        if _in(imported, 'sim') or _in(imported, 'testing'):
            return f'{board}/ must not import the simulators or test support'
        return ''
    return rule


@pytest.mark.parametrize('board, other', [('sc16a', 'dynamixel'), ('dynamixel', 'sc16a')])
def test_a_board_never_imports_the_other_board_or_the_simulators(board, other):
    assert _breaches(_board_rule(board, other)) == []


def test_a_breach_names_the_module_the_line_and_the_import(monkeypatch):
    core = f'{PACKAGE}.sc16a.core'
    monkeypatch.setitem(GRAPH, core, GRAPH[core] + [(7, f'{PACKAGE}.dynamixel.table')])
    assert _breaches(_board_rule('sc16a', 'dynamixel')) == [
        'snake_servo_driver/sc16a/core.py:7 imports snake_servo_driver.dynamixel.table:'
        ' sc16a/ must not import dynamixel/ (boards are independent)']


def test_the_simulators_use_only_the_boards_pure_modules():
    def rule(importer: str, imported: str) -> str:
        if _in(importer, 'sim') and (_in(imported, 'sc16a') or _in(imported, 'dynamixel')) \
                and imported not in PURE:
            return f'sim/ may use only the boards\' pure modules {sorted(PURE)}, not a driver core'
        return ''
    assert _breaches(rule) == []


def test_common_imports_no_board():
    def rule(importer: str, imported: str) -> str:
        if _in(importer, 'common') and not (_in(imported, 'common') or _in(imported, 'errors')):
            return 'common/ may import only common/ and errors (it is what every board shares)'
        return ''
    assert _breaches(rule) == []


def test_the_node_reaches_the_boards_only_through_the_registry():
    # So that only the chosen board is imported (an SC16A run never loads dynamixel_sdk).
    def rule(importer: str, imported: str) -> str:
        if importer in (f'{PACKAGE}.node', f'{PACKAGE}.boards') and any(
                _in(imported, part) for part in ('sc16a', 'dynamixel', 'sim', 'testing')):
            return 'the node and the registry load a board by name (boards.BOARDS), never by import'
        return ''
    assert _breaches(rule) == []


def test_no_run_time_module_imports_the_test_support():
    def rule(importer: str, imported: str) -> str:
        if _in(imported, 'testing') and not _in(importer, 'testing'):
            return 'testing/ is for tests only'
        return ''
    assert _breaches(rule) == []


def _cycle() -> list[str]:
    """One import cycle among the modules (the modules round it, first repeated), or []."""
    state: dict[str, int] = {}   # 1 on the path, 2 done
    path: list[str] = []

    def visit(name: str) -> list[str]:
        state[name] = 1
        path.append(name)
        for _, target in GRAPH.get(name, []):
            if target == name or target not in GRAPH:
                continue
            if state.get(target) == 1:
                return path[path.index(target):] + [target]
            if target not in state:
                found = visit(target)
                if found:
                    return found
        path.pop()
        state[name] = 2
        return []

    for name in GRAPH:
        if name not in state:
            found = visit(name)
            if found:
                return found
    return []


def test_no_import_cycles_between_modules():
    cycle = _cycle()
    assert not cycle, 'import cycle: ' + ' -> '.join(cycle)


def test_a_cycle_is_found_and_named(monkeypatch):
    a, b = f'{PACKAGE}.common.counters', f'{PACKAGE}.common.targets'
    monkeypatch.setitem(GRAPH, a, GRAPH[a] + [(1, b)])
    monkeypatch.setitem(GRAPH, b, GRAPH[b] + [(1, a)])
    cycle = _cycle()
    assert cycle[0] == cycle[-1] and {a, b} <= set(cycle), cycle
