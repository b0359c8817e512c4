"""docs/leaderboard.md is what agents.benchmark.leaderboard makes of the published v2 benchmark."""

from __future__ import annotations

import json

from agents.benchmark.leaderboard import PAGE, PUBLISHED, render


def test_published_leaderboard_matches_the_published_benchmark():
    agg = json.loads((PUBLISHED / "aggregate.json").read_text())
    checks = json.loads((PUBLISHED / "checks.json").read_text())
    page = PAGE.read_text()
    assert page == render(agg, checks), "re-run: python -m agents.benchmark.leaderboard"
    for name in agg:  # every row of the benchmark is on the page, ranked
        assert f"| `{name}` |" in page
    assert "Loading a model runs code" in page and "--controllers esc,abs_only" in page


def test_a_violation_is_shown_on_the_page():
    agg = json.loads((PUBLISHED / "aggregate.json").read_text())
    page = render(agg, {"probe_violations": ["probe 'nobrake' beats 'esc' in mean return"]})
    assert "**probe 'nobrake' beats 'esc' in mean return**" in page
