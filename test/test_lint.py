"""The lint and type gate, as ament packages have (ament_flake8, mypy): part of `make test`.

- ruff (pinned) with pycodestyle and pyflakes rules at 99 characters (ruff.toml) over the tree,
  and `ruff format` (the tree is formatted as it would leave it).
- mypy (pinned, mypy.ini) on the whole package, nodes included (check_untyped_defs).
- the architecture: no command imports another command, no node imports a command, the core
  never imports rclpy.
"""

import ast
import json
import subprocess
import sys
from pathlib import Path

from conftest import REPO

TREES = ['fjedr_ros', 'test', 'bench', 'docs', 'tools']
TYPED = [
    'fjedr_ros/core',
    'fjedr_ros/cli',
    'fjedr_ros/launch',
    'fjedr_ros/studies',
    'fjedr_ros/reports',
    'fjedr_ros/recording',
    'fjedr_ros/rig',
    'fjedr_ros/nodes',
]


def _ruff(*args):
    return subprocess.run(
        [sys.executable, '-m', 'ruff', 'check', '--output-format', 'json', *args, *TREES],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )


def test_ruff_finds_nothing_and_the_tree_is_formatted():
    p = _ruff()
    found = [
        f"{Path(x['filename']).relative_to(REPO)}:{x['location']['row']}: "
        f"{x['code']} {x['message']}"
        for x in json.loads(p.stdout)
    ]
    assert not found, '\n'.join(found)
    unformatted = subprocess.run(
        [sys.executable, '-m', 'ruff', 'format', '--check', *TREES],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert unformatted.returncode == 0, unformatted.stdout[-4000:]


def test_no_module_is_over_400_lines_nor_a_function_over_60():
    """The sizes the architecture issue set: a module that grows past them is split by concern
    (as nodes/actuator_*.py were), not left to grow."""
    too_long = []
    for path in sorted((REPO / 'fjedr_ros').rglob('*.py')):
        text = path.read_text(encoding='utf-8')
        name = path.relative_to(REPO)
        if text.count('\n') > 400:
            too_long.append(f'{name}: {text.count(chr(10))} lines')
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > 60:
                    too_long.append(f'{name}:{node.lineno}: {node.name} has {lines} lines')
    assert not too_long, '\n'.join(too_long)


def test_mypy_passes_on_the_typed_modules():
    p = subprocess.run(
        [sys.executable, '-m', 'mypy', '--follow-imports', 'silent', *TYPED],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert p.returncode == 0, p.stdout[-4000:]


def _imports(path):
    tree = ast.parse(path.read_text(encoding='utf-8'))
    package = '.'.join(path.relative_to(REPO).with_suffix('').parts[:-1])
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parent = package.split('.')[: len(package.split('.')) - node.level + 1]
                base = '.'.join(parent + ([base] if base else []))
            yield base
            yield from (f'{base}.{a.name}' for a in node.names)


SHARED_CLI = {'__init__', 'options'}


def test_no_command_imports_another_and_no_node_imports_a_command():
    offenders = []
    for folder in ('cli', 'nodes', 'core', 'launch', 'rig'):
        for path in (REPO / 'fjedr_ros' / folder).glob('*.py'):
            for name in _imports(path):
                # cli/options.py is the parser pieces commands share, no command
                if name.startswith('fjedr_ros.cli.') and name.split('.')[2] not in SHARED_CLI:
                    offenders.append(f'{path.relative_to(REPO)} imports {name}')
    assert not offenders, '\n'.join(offenders)


def test_the_core_never_imports_rclpy():
    for path in (REPO / 'fjedr_ros' / 'core').rglob('*.py'):
        assert not any(n == 'rclpy' or n.startswith('rclpy.') for n in _imports(path)), path


# the layers, lowest first: a module imports its own layer and those below it, never one above
LAYERS = ('core', 'recording', 'reports', 'studies', 'rig', 'nodes', 'launch', 'cli')
ROS_LAYERS = ('nodes', 'launch')  # the only ones that import rclpy


def _layer_of(module):
    parts = module.split('.')
    return parts[1] if len(parts) > 1 and parts[0] == 'fjedr_ros' and parts[1] in LAYERS else None


def test_each_layer_imports_only_the_layers_below_it():
    offenders = []
    for path in (REPO / 'fjedr_ros').rglob('*.py'):
        own = path.relative_to(REPO / 'fjedr_ros').parts[0]
        if own not in LAYERS:
            continue
        for name in _imports(path):
            other = _layer_of(name)
            if other is not None and LAYERS.index(other) > LAYERS.index(own):
                offenders.append(f'{path.relative_to(REPO)} ({own}) imports {name} ({other})')
            if (name == 'rclpy' or name.startswith('rclpy.')) and own not in ROS_LAYERS:
                offenders.append(f'{path.relative_to(REPO)} ({own}) imports {name}')
    assert not offenders, '\n'.join(offenders)


def test_the_package_top_holds_only_its_layers():
    top = sorted(p.name for p in (REPO / 'fjedr_ros').iterdir() if p.suffix == '.py')
    folders = sorted(
        p.name for p in (REPO / 'fjedr_ros').iterdir() if p.is_dir() and p.name != '__pycache__'
    )
    assert top == ['__init__.py'] and folders == sorted(LAYERS)


def test_every_test_file_has_its_layer():
    from conftest import LAYER_OF_FILE

    listed = [name for names in LAYER_OF_FILE.values() for name in names]
    files = sorted(p.stem for p in (REPO / 'test').glob('test_*.py'))
    assert sorted(listed) == files, set(files) ^ set(listed)


def test_every_core_module_says_what_it_exports():
    """__all__ in each module of the core: its public names, so that what a layer above may use
    is written down (and a star import takes no imported name with it)."""
    missing = []
    for path in sorted((REPO / 'fjedr_ros' / 'core').rglob('*.py')):
        if path.name == '__init__.py':
            continue
        tree = ast.parse(path.read_text(encoding='utf-8'))
        targets = [t for n in tree.body if isinstance(n, ast.Assign) for t in n.targets]
        if not any(getattr(t, 'id', None) == '__all__' for t in targets):
            missing.append(str(path.relative_to(REPO)))
    assert not missing, missing
