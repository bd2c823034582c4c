"""Issue-18 comparison on reduced settings, through ``examples/compare_compensators.py``.

Every figure is compared with the other methods of the same call (the same record, reference,
noise seed and tuning budget).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

_SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "compare_compensators.py"


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("compare_compensators", _SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks the module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def msma(study, tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    assert study.main(["--quick", "--plants", "msma", "--out", str(out)]) == 0
    return out, json.loads((out / "results.json").read_text())[0]


def test_msma_table_and_figure_written(msma):
    out, res = msma
    assert (out / "compare_msma.png").stat().st_size > 10_000
    assert set(res["rows"]) == {"paper", "inverse", "inversion_free"}
    for row in res["rows"].values():
        assert all(np.isfinite(row[c]) for c in ("open_loop", "open_loop_disturbed", "hybrid",
                                                  "hybrid_disturbed"))
        # the PI loop removes model error; it cannot act before the onset lets the output move
        assert row["hybrid"] <= row["open_loop"]
    # the swarm keeps the inversion-free gain within its step-size limit
    assert 0.0 < res["inversion_free_gain"] <= res["gain_limit"]


def test_msma_inversion_free_lags_at_the_onset(msma):
    """Where the MSMA's slope vanishes the integral loop has little to push against: its
    hybrid's error in the onset window exceeds the rest and the exact inverse's there."""
    _, res = msma
    ifree, inv = res["rows"]["inversion_free"], res["rows"]["inverse"]
    for row in (ifree, inv):
        assert row["hybrid"] == pytest.approx(max(row["hybrid_onset"], row["hybrid_elsewhere"]),
                                              rel=1e-12)
    assert ifree["hybrid_onset"] > ifree["hybrid_elsewhere"]
    assert ifree["hybrid_onset"] > inv["hybrid_onset"]
