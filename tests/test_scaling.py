"""Tests of the agent-scaling benchmark (``benchmarks/scaling.py``) and its section of the report."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from marl.bench.report import scaling_section

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import scaling

# ---- agent scaling ---------------------------------------------------------------------------------------


class _Work:
    def outer(self, x):
        return self.inner(x) + 1

    def inner(self, x):
        return x * 2


def test_section_timer_counts_nested_calls_once_and_uninstalls():
    timer = scaling.SectionTimer()
    timer.wrap(_Work, "outer", "learning")
    timer.wrap(_Work, "inner", "env")
    work = _Work()
    assert work.outer(3) == 7
    assert timer.seconds["learning"] > 0 and timer.seconds["env"] == 0  # inner ran inside outer: counted there
    assert work.inner(3) == 6
    assert timer.seconds["env"] > 0
    timer.uninstall()
    assert _Work.outer.__qualname__ == "_Work.outer" and "timed" not in repr(vars(_Work)["inner"])


def test_scaling_budgets_shrink_with_the_agents():
    assert [scaling.budget_for(n, 1.0) for n in (3, 5, 10, 20, 50)] == [10_000, 8_000, 5_000, 3_000, 1_500]
    assert scaling.budget_for(4, 0.5) == 4_000  # between two Ns: the larger N's budget
    assert scaling.budget_for(100, 1.0) == 1_500


def test_measure_times_every_part_of_a_prompted_run(tmp_path):
    params = {"prompt_config.warmup_episodes": 4, "batch_size": 4}
    row = scaling.measure(3, "tree", 300, eval_episodes=2, seed=0, params=params, folder=tmp_path)
    assert row["budget"] == 300 and row["eval_episodes"] == 2
    assert row["tree_nodes"] > 0 and 0 < row["prompt_ratio_last100"] <= 1
    parts = row["parts_cpu_s_per_1k"]
    assert set(parts) == {"env", "acting", "learning", "tree", "predictor", "other"}
    assert all(parts[p] > 0 for p in ("env", "acting", "learning", "tree", "predictor"))
    assert sum(parts.values()) == pytest.approx(row["cpu_s_per_1k"], rel=1e-6)
    plain = {**row, "prompt": "none", "cpu_s_per_1k": row["cpu_s_per_1k"] / 2, "tree_nodes": None}
    text = scaling.markdown([row, plain])
    assert "| 3 | QMIX+tree | 300 |" in text and "| 2.00x |" in text and "Where the training time goes" in text


@pytest.mark.slow
def test_scaling_sweep_runs_each_configuration_in_its_own_process(tmp_path):
    args = ["--out", str(tmp_path), "--agents", "3", "--prompts", "none", "tree", "--budget-scale", "0.04"]
    args += ["--eval-episodes", "2", "--params", "prompt_config.warmup_episodes:4", "batch_size:4"]
    assert scaling.main(args, echo=lambda line: None) == 0
    rows = json.loads((tmp_path / scaling.JSON_FILE).read_text())["rows"]
    assert [(row["prompt"], row["budget"]) for row in rows] == [("none", 400), ("tree", 400)]
    assert rows[0]["tree_nodes"] is None and rows[1]["tree_nodes"] > 0
    assert all(row["peak_rss_mb"] > 50 for row in rows)
    assert "| 3 | QMIX+tree | 400 |" in (tmp_path / scaling.MARKDOWN_FILE).read_text()


def test_report_scaling_section_embeds_the_tables_and_draws_cost_against_agents(tmp_path):
    rows = [
        {"n_agents": n, "prompt": prompt, "cpu_s_per_1k": n * k, "peak_rss_mb": 500.0 + n}
        for n in (3, 10)
        for prompt, k in (("none", 1.0), ("tree", 1.5))
    ]
    rows.append({"n_agents": 50, "prompt": "tree", "budget": 10, "error": "boom"})  # failed configs are left out
    (tmp_path / scaling.JSON_FILE).write_text(json.dumps({"rows": rows}))
    (tmp_path / scaling.MARKDOWN_FILE).write_text("| N | method |\n")
    text = scaling_section(tmp_path, tmp_path / "s.png")
    assert text.startswith("## Agent scaling") and "| N | method |" in text and "![agent scaling](s.png)" in text
    assert (tmp_path / "s.png").stat().st_size > 1000
    with pytest.raises(FileNotFoundError, match="run benchmarks/scaling.py"):
        scaling_section(tmp_path / "missing", tmp_path / "t.png")
