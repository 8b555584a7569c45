""".ci/run: the test command on 3.11 and 3.12 (each in its own tree), failures named by version.

The script runs on a throwaway git repository holding a copy of it, with fake ``make``,
``python3.11`` and ``python3.12`` first on PATH: the fake make logs each call (directory,
interpreter, target) and fails where the test says; nothing is built.
"""

from __future__ import annotations

import os
from pathlib import Path
import shutil
import subprocess

import pytest

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(not all(shutil.which(t) for t in ('bash', 'git', 'tar')),
                                reason='needs bash, git and tar')

FAKE_MAKE = r'''#!/bin/sh
# make -C DIR --no-print-directory PYTHON=... TARGET: log it, fail as $FAIL says
dir=$2 python=${4#PYTHON=} target=$5
test -f "$dir/.ci/run" || { echo "no tree at $dir"; exit 3; }
echo "$dir|$python|$target" >> "$MAKE_LOG"
echo "making $target"
case " $FAIL " in *" $("$python" -c v)-$target "*) echo "$target broke"; exit 1;; esac
exit 0
'''


@pytest.fixture
def ci(tmp_path: Path) -> dict[str, Path]:
    repo = tmp_path / 'repo'
    (repo / '.ci').mkdir(parents=True)
    shutil.copy2(REPO / '.ci' / 'run', repo / '.ci' / 'run')
    (repo / 'README.md').write_text('a tracked file\n')
    subprocess.run(['git', 'init', '-q', str(repo)], check=True)
    subprocess.run(['git', '-C', str(repo), 'add', '.'], check=True)
    bin_dir = tmp_path / 'bin'
    bin_dir.mkdir()
    (bin_dir / 'make').write_text(FAKE_MAKE)
    for version in ('3.11', '3.12'):   # any -c: exit 0, printing its version
        (bin_dir / f'python{version}').write_text(f'#!/bin/sh\necho {version}.9\n')
    for path in bin_dir.iterdir():
        path.chmod(0o755)
    return {'repo': repo, 'bin': bin_dir, 'log': tmp_path / 'make.log', 'tmp': tmp_path}


def run_ci(ci: dict[str, Path], fail: str = '') -> tuple[int, list[str], list[list[str]]]:
    env = dict(os.environ, PATH=f'{ci["bin"]}{os.pathsep}{os.environ["PATH"]}', CI='true',
               MAKE_LOG=str(ci['log']), FAIL=fail, TMPDIR=str(ci['tmp']))
    env.pop('MAKEFLAGS', None)
    out = subprocess.run(['bash', str(ci['repo'] / '.ci' / 'run')], env=env,
                         capture_output=True, text=True, timeout=120)
    calls = [line.split('|') for line in ci['log'].read_text().splitlines()]
    return out.returncode, (out.stdout + out.stderr).splitlines(), calls


def test_both_interpreters_build_and_test_each_in_its_own_tree(ci):
    code, lines, calls = run_ci(ci)
    assert code == 0, lines
    trees = {python: d for d, python, target in calls if target == 'test'}
    assert set(trees) == {str(ci['bin'] / 'python3.11'), str(ci['bin'] / 'python3.12')}
    assert trees[str(ci['bin'] / 'python3.11')] == str(ci['repo'])
    assert trees[str(ci['bin'] / 'python3.12')] != str(ci['repo'])     # a copy
    for python in trees:
        assert [t for _, p, t in calls if p == python and t in ('build', 'test')] == \
            ['build', 'test']
    assert {t for _, _, t in calls} == {'build', 'test', 'lint', 'typecheck'}
    assert '[3.12] making test' in lines and '[3.11] making test' in lines
    assert not list(ci['tmp'].glob('adp_tracker-ci.*'))            # the copy is removed


def test_a_failure_on_one_interpreter_names_it(ci):
    code, lines, calls = run_ci(ci, fail='3.12.9-test')
    assert code != 0
    assert '[3.12] test broke' in lines
    assert any(line.startswith('ci: CPython 3.11.9') and ': ok' in line for line in lines)
    assert any(line.startswith('ci: CPython 3.12.9') and 'make test FAILED' in line
               for line in lines)
    assert lines[-1].startswith('ci: FAILED on CPython 3.12.9') and '[3.12]' in lines[-1]
    assert [t for _, p, t in calls if p.endswith('python3.11')].count('test') == 1


def test_a_failed_build_skips_that_interpreters_tests_only(ci):
    code, lines, calls = run_ci(ci, fail='3.11.9-build')
    assert code != 0
    assert lines[-1].startswith('ci: FAILED on CPython 3.11.9')
    assert any('make build FAILED' in line for line in lines)
    tested = [p for _, p, t in calls if t == 'test']
    assert tested == [str(ci['bin'] / 'python3.12')]
