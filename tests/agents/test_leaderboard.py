"""Each published leaderboard (docs/leaderboard_v3.md, docs/leaderboard.md) is what
agents.benchmark.leaderboard makes of its published benchmark."""

from __future__ import annotations

import json

import pytest

from agents.benchmark.leaderboard import PAGES, PUBLISHED, main, render


@pytest.mark.parametrize("results", list(PAGES), ids=lambda p: p.name)
def test_published_leaderboard_matches_the_published_benchmark(results):
    agg = json.loads((results / "aggregate.json").read_text())
    checks = json.loads((results / "checks.json").read_text())
    page = PAGES[results].read_text()
    assert page == render(agg, checks), "re-run: python -m agents.benchmark.leaderboard"
    env_id = next(iter(agg.values()))["env_id"]
    assert page.startswith(f"# Leaderboard: `{env_id.split('/')[-1]}`")
    assert f"trailer-env bench --env {env_id} " in page  # the submission runs on the page's task
    for name in agg:  # every row of the benchmark is on the page, ranked
        assert f"| `{name}` |" in page
    assert "Loading a model runs code" in page and "--controllers esc,abs_only" in page


def test_a_violation_is_shown_on_the_page():
    agg = json.loads((PUBLISHED / "aggregate.json").read_text())
    page = render(agg, {"probe_violations": ["probe 'nobrake' beats 'esc' in mean return"]})
    assert "**probe 'nobrake' beats 'esc' in mean return**" in page


def test_one_page_needs_both_its_results_and_its_page(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--results", str(PUBLISHED)])
    assert "--results and --out go together" in capsys.readouterr().err
    out = tmp_path / "lb.md"
    assert main(["--results", str(PUBLISHED), "--out", str(out)]) == 0
    assert out.read_text() == PAGES[PUBLISHED].read_text()
