"""The README runs: every shell block's commands verbatim, and every Python block.

Each block runs in a fresh temporary folder ``tmp/run`` with ``hystcomp`` on the PATH, the
package from this checkout on ``PYTHONPATH`` and ``HYSTCOMP_QUICK=1`` (the reduced settings the
README names). ``tmp/shared`` links to the shared folder beside the repository (the measured
piezo record), so the README's ``../shared/...`` paths resolve; a block that needs it is
skipped when it is absent. Three command segments are not re-run here: ``pip install ...``
(this checkout is already importable; CI installs it once), ``python -m pytest`` (this suite
itself) and ``python -m sphinx ...`` (the documentation build, which ``tests/test_docs.py``
runs on a copy of ``docs/`` with the same flags).

Figures the README states beside the piezo commands are compared with what those commands
print (they do not depend on the quick settings).
"""

from __future__ import annotations

import os
import re
import stat
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
_NOT_RERUN = (re.compile(r"^pip install "), re.compile(r"^python -m pytest\b"),
              re.compile(r"^python -m sphinx -W -b html docs\b"))


def _blocks(language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", README, flags=re.M | re.S)


def _commands(block: str) -> list[str]:
    """The block's commands: continuation lines joined, comments and blank lines dropped."""
    text = re.sub(r"\\\n\s*", " ", block)
    return [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]


def _segments(command: str) -> list[str]:
    return [seg.strip() for seg in command.split("&&")
            if not any(p.match(seg.strip()) for p in _NOT_RERUN)]


def _shared() -> Path | None:
    for base in (ROOT.parent, *ROOT.parents):
        if (base / "shared" / "data" / "piezo-150V-1Hz.csv").is_file():
            return base / "shared"
    return None


@pytest.fixture
def workdir(tmp_path):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    shim = bin_dir / "hystcomp"
    shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m hystcomp "$@"\n')
    shim.chmod(shim.stat().st_mode | stat.S_IEXEC)
    shared = _shared()
    if shared is not None:
        (tmp_path / "shared").symlink_to(shared, target_is_directory=True)
    run = tmp_path / "run"
    run.mkdir()
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
               PYTHONPATH=str(ROOT / "src"), HYSTCOMP_QUICK="1", MPLBACKEND="Agg")
    return run, env, shared


def _run(line: str, cwd: Path, env: dict) -> str:
    proc = subprocess.run(["bash", "-c", f"set -eo pipefail; {line}"], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"{line}\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def test_readme_has_the_blocks_this_test_expects():
    shell = _blocks("bash")
    assert len(shell) >= 3 and _blocks("python")
    quickstart = _commands(shell[0])
    assert len(quickstart) == 2 and quickstart[0].startswith("pip install . && hystcomp ")


@pytest.mark.parametrize("index", range(len(_blocks("bash"))))
def test_shell_block_runs_verbatim(index, workdir):
    run, env, shared = workdir
    block = _blocks("bash")[index]
    if "../shared/" in block and shared is None:
        pytest.skip("the shared data folder beside the repository is absent")
    outputs = [_run(seg, run, env) for cmd in _commands(block) for seg in _segments(cmd)]
    if "piezo-150V-1Hz.csv" in block:
        _check_piezo_figures("\n".join(outputs))


def _check_piezo_figures(out: str) -> None:
    stated = float(re.search(r"prints the validation NRMSE, ([\d.]+) %", README).group(1))
    printed = float(re.search(r"validation: .*NRMSE ([\d.]+) %", out).group(1))
    assert printed == stated
    rate = float(re.search(r"error_rate_percent\s+(\S+) %", out).group(1))
    assert rate <= 1e-9 * 100          # round-off: <= 1e-9 of the reference range


@pytest.mark.parametrize("index", range(len(_blocks("python"))))
def test_python_block_runs(index, workdir):
    run, env, _ = workdir
    (run / "snippet.py").write_text(_blocks("python")[index], encoding="utf-8")
    proc = subprocess.run([sys.executable, "snippet.py"], cwd=run, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
