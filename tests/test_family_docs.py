"""Every model-family section of ``docs/families.md`` with a Python block states what it
prints: the block runs in a fresh process and the numbers after "It prints" in its section are
the numbers it printed, in order (a section added later is checked the same way)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = (ROOT / "docs" / "families.md").read_text(encoding="utf-8")
NUMBER = r"-?\d+\.\d+"


def _sections() -> dict[str, str]:
    """The ``## `` sections of the page whose text has a Python block and says what it
    prints."""
    parts = re.split(r"^## (.+)$", PAGE, flags=re.M)[1:]
    return {title: body for title, body in zip(parts[::2], parts[1::2])
            if "```python\n" in body and "It prints " in body}


def test_the_family_sections_with_blocks_are_found():
    assert set(_sections()) == {"PI with creep (`pi-creep`)", "Rate-dependent PI (`rate-pi`)",
                                "Rate-dependent PI with a low-passed rate (`rate-pi-lp`)",
                                "Hammerstein model (`hammerstein`)",
                                "Hysteretic oscillator (`hysteretic-oscillator`)",
                                "Duhem oscillator (`duhem-oscillator`)",
                                "Butterfly loops (`pi-poly`)"}


@pytest.mark.parametrize("title", list(_sections()))
def test_a_family_section_states_what_its_block_prints(title, tmp_path):
    section = _sections()[title]
    block = re.search(r"```python\n(.*?)```", section, flags=re.S).group(1)
    (tmp_path / "block.py").write_text(block, encoding="utf-8")
    proc = subprocess.run([sys.executable, "block.py"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT / "src")))
    assert proc.returncode == 0, proc.stderr
    printed = re.findall(NUMBER, proc.stdout)
    stated = re.search(r"It prints (.*?)\.(?:\s|$)", section.replace("\n", " ")).group(1)
    assert printed and printed == re.findall(NUMBER, stated)
