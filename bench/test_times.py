"""How long each test file takes, from a run of the suite (pytest's JUnit XML report).

    make test JUNIT=/tmp/t     # the whole suite, as CI runs it: /tmp/t.xml
    make check JUNIT=/tmp/t    # the fast tier: /tmp/t.check.xml
    python bench/test_times.py /tmp/t.xml --check /tmp/t.check.xml \
        --write docs/test_times.md

Per file: its tests, the time they took (pytest's own per-test times: set-up, call and tear-down),
and how many of them are in the fast tier (not marked slow); then the totals and the wall time
of each run, side by side. A test's time is its own (set-up, call, tear-down) on a machine that
ran two other tests beside it (Makefile: three workers).
"""

import argparse
import os
import platform
import xml.etree.ElementTree as ET
from collections import defaultdict

from benchlib import publish


def read(*paths):
    """{file: [(test, seconds, outcome)]} and the wall time (s) of the runs, added up."""
    files = defaultdict(list)
    wall = 0.0
    for path in paths:
        wall += _read(path, files)
    return files, wall


def _read(path, files):
    root = ET.parse(path).getroot()
    suite = root if root.tag == 'testsuite' else root.find('testsuite')
    for case in suite.iter('testcase'):
        outcome = 'passed'
        for tag in ('failure', 'error', 'skipped'):
            if case.find(tag) is not None:
                outcome = tag
        parts = case.get('classname', '').split('.')
        module = next((p for p in parts if p.startswith('test_')), parts[-1] or '?')
        name = case.get('name', '')
        if '@' in name.rpartition(']')[2]:  # the xdist group the suite ran it in (conftest)
            name = name.rpartition('@')[0]
        files[f'{module}.py'].append((name, float(case.get('time', 0.0)), outcome))
    return float(suite.get('time', 0.0))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('suite', nargs='+', help="the whole suite's JUnit XML files (make test)")
    parser.add_argument('--check', help="the fast tier's JUnit XML (make check)")
    parser.add_argument('--write', metavar='FILE', help='also write the page (docs/test_times.md)')
    args = parser.parse_args()
    files, wall = read(*args.suite)
    fast, fast_wall = read(args.check) if args.check else ({}, None)
    lines = [
        f'Machine: {platform.machine()}, {os.cpu_count()} cores. The whole suite (`make test`) '
        f'ran {sum(len(t) for t in files.values())} tests in {wall / 60:.1f} min'
        + (
            f'; the fast tier (`make check`) {sum(len(t) for t in fast.values())} tests in '
            f'{fast_wall / 60:.1f} min.'
            if fast_wall is not None
            else '.'
        ),
        '',
        '| file | tests | seconds | slowest test | its seconds | in the fast tier '
        '| their seconds |',
        '|---|---|---|---|---|---|---|',
    ]
    for name, tests in sorted(files.items(), key=lambda item: -sum(t for _, t, _ in item[1])):
        slowest = max(tests, key=lambda t: t[1])
        quick = fast.get(name, [])
        lines.append(
            f'| {name} | {len(tests)} | {sum(t for _, t, _ in tests):.0f} | `{slowest[0]}` | '
            f'{slowest[1]:.0f} | {len(quick)} | {sum(t for _, t, _ in quick):.0f} |'
        )
    outcomes = defaultdict(int)
    for tests in files.values():
        for _, _, outcome in tests:
            outcomes[outcome] += 1
    lines += [
        '',
        'Outcomes of the whole suite: '
        + ', '.join(f'{n} {k}' for k, n in sorted(outcomes.items()))
        + '.',
    ]
    publish(lines, args.write, 'How long the tests take', 'test_times.py')


if __name__ == '__main__':
    main()
