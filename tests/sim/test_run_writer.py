"""RunWriter's metrics rows and summary: close pairs by agent id, a non-finite pose."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from visswarm_fly.rundir.writer import RunWriter


def _strict_json(path: Path) -> dict[str, object]:
    def refuse(name: str) -> None:
        raise ValueError(f"{name} in {path}")

    data: dict[str, object] = json.loads(path.read_text(), parse_constant=refuse)
    return data


def test_close_pairs_by_id_and_a_nan_pose_leaves_the_summary_valid(tmp_path: Path) -> None:
    ids = [7, 3, 9]
    p = np.array([[0.0, 0, 10], [2.0, 0, 10], [10.0, 0, 10]])
    v = np.zeros((3, 3))
    with RunWriter(tmp_path, "m", ids) as writer:
        first = writer.add_metrics(0.0, p, v, ids=ids)
        assert first is not None and first.dmin == 2.0 and first.davgmin == (2 + 2 + 8) / 3
        bad = p.copy()
        bad[2, 1] = np.nan  # a diverged / bad pose: nan distances, no exception
        bad[0, 0] = 1.5  # 7 and 3 still 0.5 m apart: counted (same pair)
        second = writer.add_metrics(0.1, bad, v, ids=ids)
        assert second is not None and math.isnan(second.dmin) and math.isnan(second.davgmin)
        assert writer.pairs_below_safety == 1
        summary = writer.close(plots=False)
    assert summary["pairs_below_3m"] == 1 and summary["close_pairs"] == [[3, 7]]
    assert summary["min_dmin"] == 2.0  # the nan tick has no distances to count
    assert summary["mean_davgmin"] == 4.0
    assert summary["final_com"] == [4.5, None, 10.0]
    assert _strict_json(tmp_path / "summary.json")["mean_davgmin"] == 4.0
    rows = (tmp_path / "metrics.csv").read_text().splitlines()
    assert rows[2].startswith("0.1000,nan,nan,")
