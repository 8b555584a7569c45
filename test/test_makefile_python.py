"""The Makefile picks its interpreter (3.12, else 3.11) and rebuilds what another one made.

Each test runs ``make -n`` (nothing is built) on the repository's Makefile in a sandbox: the
files the Makefile names, a PATH holding only ``find``, ``head`` and fake interpreters (shell
scripts that print what the Makefile asks a Python: implementation, version, path), and
venv and install records as a previous run would have left them.
"""

from __future__ import annotations

import os
from pathlib import Path
import shutil
import subprocess

import pytest

REPO = Path(__file__).resolve().parents[1]
MAKE = shutil.which('make')
pytestmark = pytest.mark.skipif(MAKE is None, reason='no make')


def fake_python(bin_dir: Path, name: str, version: str | None) -> Path:
    """``name`` printing "CPython VERSION PATH" whatever it is asked; None: a broken shim."""
    path = bin_dir / name
    if version is None:   # what a pyenv shim of a version that is not selected does
        body = f'echo "pyenv: {name}: command not found" >&2\nexit 127\n'
    else:
        body = f'echo "CPython {version} {path}"\n'
    path.write_text('#!/bin/sh\n' + body)
    path.chmod(0o755)
    return path


@pytest.fixture
def sandbox(tmp_path: Path) -> Path:
    """A tree with what the Makefile's rules name (empty), and an empty bin/."""
    tree = tmp_path / 'tree'
    for d in ('adp_tracker', 'sim_node', 'config', 'launch', 'resource'):
        (tree / d).mkdir(parents=True)
    for f in ('requirements.txt', 'setup.py', 'setup.cfg', 'package.xml',
              'resource/adp_tracker', 'adp_tracker/__init__.py'):
        (tree / f).write_text('')
        os.utime(tree / f, (1_000_000, 1_000_000))   # older than any stamp below
    (tmp_path / 'bin').mkdir()
    for tool in ('find', 'head'):
        (tmp_path / 'bin' / tool).symlink_to(shutil.which(tool))
    return tree.resolve()


def make(tree: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``make -n ARGS`` in ``tree``, with ``tree/../bin`` as the whole PATH."""
    env = {'PATH': str(tree.parent / 'bin')}   # no MAKEFLAGS or PYTHON of the caller's
    return subprocess.run([MAKE, '--no-print-directory', '-C', str(tree), '-f',
                           str(REPO / 'Makefile'), '-n', *args], env=env, capture_output=True,
                          text=True, timeout=60)


def made_venv(tree: Path, record: str | None, python_id: str | None = None) -> None:
    """A finished .venv: its stamp, and its record (None: none, as before records)."""
    venv = tree / '.venv'
    (venv / 'bin').mkdir(parents=True)
    if record is not None:
        (venv / '.python').write_text(record + '\n')
    if python_id is not None:   # what its bin/python says
        (venv / 'bin' / 'python').write_text(f'#!/bin/sh\necho "{python_id}"\n')
        (venv / 'bin' / 'python').chmod(0o755)
    (venv / '.installed').write_text('')


@pytest.mark.parametrize(('on_path', 'chosen'), [
    ({'python3.12': '3.12.3', 'python3.11': '3.11.2'}, 'python3.12'),
    ({'python3.12': '3.12.3'}, 'python3.12'),                  # Ubuntu 24.04: only 3.12
    ({'python3.11': '3.11.2'}, 'python3.11'),                  # Debian 12
    ({'python3.12': None, 'python3.11': '3.11.7'}, 'python3.11'),  # 3.12 a broken shim
])
def test_the_first_of_312_and_311_that_runs_makes_the_venv(sandbox, on_path, chosen):
    for name, version in on_path.items():
        fake_python(sandbox.parent / 'bin', name, version)
    out = make(sandbox, 'venv')
    assert out.returncode == 0, out.stderr
    assert f'\n{chosen} -m venv ' in '\n' + out.stdout
    assert f"CPython {on_path[chosen]} {sandbox.parent / 'bin' / chosen}" in out.stdout  # record


@pytest.mark.parametrize('on_path', [{}, {'python3.10': '3.10.13', 'python3.12': None}])
def test_without_312_or_311_one_line_says_which_versions_work(sandbox, on_path):
    for name, version in on_path.items():
        fake_python(sandbox.parent / 'bin', name, version)
    for target in ('demo', 'test'):
        out = make(sandbox, target)
        assert out.returncode != 0 and out.stdout == ''
        assert len(out.stderr.splitlines()) == 1, out.stderr
        assert 'neither python3.12 nor python3.11 runs here' in out.stderr
        assert 'need CPython 3.12 or 3.11' in out.stderr and 'PYTHON=' in out.stderr
    assert make(sandbox, 'clean').returncode == 0            # cleaning needs no Python


@pytest.mark.parametrize(('version', 'said'), [
    ('3.10.13', 'is CPython 3.10.13'),
    (None, 'does not run (pyenv: python3.10: command not found)'),
])
def test_an_unusable_python_named_by_the_user_is_one_line(sandbox, version, said):
    fake_python(sandbox.parent / 'bin', 'python3.12', '3.12.3')
    named = fake_python(sandbox.parent / 'bin', 'python3.10', version)
    out = make(sandbox, 'test', f'PYTHON={named}')
    assert out.returncode != 0 and out.stdout == ''
    assert len(out.stderr.splitlines()) == 1, out.stderr
    assert f'PYTHON={named} {said}' in out.stderr and 'CPython 3.12 or 3.11' in out.stderr


def test_a_python_named_by_the_user_wins(sandbox):
    fake_python(sandbox.parent / 'bin', 'python3.12', '3.12.3')
    named = fake_python(sandbox.parent / 'bin', 'python3.11', '3.11.2')
    out = make(sandbox, 'venv', f'PYTHON={named}')
    assert out.returncode == 0 and f'{named} -m venv ' in out.stdout


def test_the_venv_is_reused_for_its_interpreter_and_rebuilt_for_another(sandbox):
    bin_dir = sandbox.parent / 'bin'
    py311 = fake_python(bin_dir, 'python3.11', '3.11.7')
    made_venv(sandbox, f'CPython 3.11.7 {py311}')
    out = make(sandbox, 'venv')
    assert out.returncode == 0 and "Nothing to be done for 'venv'" in out.stdout
    fake_python(bin_dir, 'python3.12', '3.12.3')                # now 3.12 is there
    out = make(sandbox, 'venv')
    assert out.returncode == 0
    assert f'.venv was made with CPython 3.11.7 {py311}: rebuilding it' in out.stdout
    assert 'python3.12 -m venv --clear .venv' in out.stdout


def test_a_venv_from_before_records_is_asked_what_it_was_made_with(sandbox):
    bin_dir = sandbox.parent / 'bin'
    py311 = fake_python(bin_dir, 'python3.11', '3.11.7')
    made_venv(sandbox, None, python_id=f'CPython 3.11.7 {py311}')
    assert "Nothing to be done for 'venv'" in make(sandbox, 'venv').stdout
    out = make(sandbox, 'venv', 'PYTHON=' + str(fake_python(bin_dir, 'python3.12', '3.12.3')))
    assert '-m venv --clear .venv' in out.stdout


def test_the_install_is_rebuilt_for_another_interpreter_or_venv(sandbox):
    py312 = fake_python(sandbox.parent / 'bin', 'python3.12', '3.12.3')
    made_venv(sandbox, f'CPython 3.12.3 {py312}')
    record = sandbox / 'install' / '.python'
    stamp = sandbox / 'install' / 'adp_tracker' / 'share' / 'adp_tracker' / 'package.xml'
    stamp.parent.mkdir(parents=True)
    stamp.write_text('')
    wanted = f'CPython 3.12.3 {py312} {sandbox}/.venv/bin/python'
    for built_with, rebuilt in [(wanted, False),
                                (f'CPython 3.11.7 /usr/bin/python3.11 {sandbox}/.venv/bin/python',
                                 True),
                                (f'CPython 3.12.3 {py312} /elsewhere/.venv/bin/python', True)]:
        record.write_text(built_with + '\n')
        out = make(sandbox, 'build')
        assert out.returncode == 0, out.stderr
        if rebuilt:
            assert 'rm -rf build install' in out.stdout and 'colcon' in out.stdout
            assert f"'{wanted}' > install/.python" in out.stdout
        else:
            assert "Nothing to be done for 'build'" in out.stdout
    record.unlink()                                          # an install from before records
    assert 'rm -rf build install' in make(sandbox, 'build').stdout
