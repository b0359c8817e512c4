"""The metrics of one v2 episode (definitions: :mod:`agents.benchmark.bench_v2`), apart from the
benchmark's runner so that :mod:`agents.benchmark.evaluation` can measure a v2 episode without an
import cycle."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from trailer_env.envs.v2.layout import is_success

__all__ = ["episode_metrics"]


def episode_metrics(record: dict[str, Any]) -> dict[str, Any]:
    """The metrics of one recorded episode (:func:`agents.benchmark.evaluation.run_episode`)."""
    infos = record["infos"]
    steps = infos[1:]
    term = str(steps[-1].get("termination", "none")) if steps else "none"
    request = np.array([float(f["decel_request"]) for f in steps])
    deficit = np.array([float(f["decel_deficit"]) for f in steps])
    asked = request > 0.0
    total = float(request[asked].sum())
    delivered = 1.0 - float(deficit[asked].sum()) / total if total > 0.0 else math.nan
    return {
        "scenario": str(infos[0]["episode_draw"]["scenario"]),
        "return": float(np.sum(record["rewards"])),
        "length": len(steps),
        "termination": term,
        "success": is_success(term, infos[0]["episode_draw"]["hazard_kind"] != "none"),
        "collision": term == "collision",
        "rollover": term == "rollover",
        "jackknife": term in ("jackknife", "spin_out"),
        "lane_departure": term == "lane_departure",
        "decel_delivered": delivered,
        "peak_ltr": float(max((abs(float(f["ltr"])) for f in steps), default=0.0)),
        "cost": float(sum(float(f["cost"]) for f in steps)),
        "rms_lane_offset": float(np.sqrt(np.mean([float(f["state"]["ey"]) ** 2 for f in steps])))
        if steps
        else 0.0,
    }
