"""
The report of a ``marl bench`` results folder: ``marl report DIR`` writes the markdown (``DIR/report.md``, or
``--out``), PNG figures next to it and ``DIR/report.json``. Generated files only: the hand-written reading of a
results set lives in ``docs/``.

What it measures (the rules that keep it honest):

- the **greedy evaluation return** of the utility policy (no predictor, separate eval envs, ``eval_episodes``
  per point) is the only return the tables and the threshold use; mean ± std over seeds;
- **steps-to-threshold**: the first evaluation step at which the seed-mean return reaches 90 % of the way from
  the uniform-random policy's return (measured here, cached in ``random_policy.json``) to the plain learner's
  final return, and the speed-up plain / prompted;
- where a task's family has a hand-written **heuristic** (``marl eval --policy heuristic``), its return on the
  random policy's episodes (``heuristic_policy.json``) as an upper reference line, and each method's final
  return as a share of the way from random to it;
- the **training-episode return** (``rollout/ep_rew_mean``: ε-greedy, predictor-driven steps included) in its
  own, labelled figure and table, never in place of the evaluation;
- wall-clock per 1k steps (``runs.csv``) and the prompting overhead ratio; the prompted-step ratio over
  training (paper Fig. 9), tree size and predictor accuracy, which say why prompting did or did not help.

``report.json`` holds every aggregated number and curve, small enough to commit without ``raw/``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from marl.bench.aggregate import (
    COLLABORATIVE_FILE,
    HEURISTIC_FILE,
    PROMPT_ORDER,
    PROMPT_RATIO,
    RANDOM_FILE,
    THRESHOLD_FRACTION,
    TRAIN_RETURN,
    WIN_RATE,
    RunData,
    SeedCurve,
    heuristic_baselines,
    load_runs,
    mean_std,
    random_baselines,
    seed_curve,
    threshold_return,
    values_at,
)
from marl.bench.plan import load_plan, method_key
from marl.bench.records import SUMMARY_FILE
from marl.bench.report_figures import plot_ablations, plot_collaborative, plot_methods, plot_scaling
from marl.bench.report_tables import (
    TIMES,
    ablation_section,
    collaborative_table,
    diagnostics_table,
    findings,
    format_steps,
    reference_table,
    return_table,
    threshold_rows,
    threshold_table,
    wall_table,
)
from marl.plotting import RunCurve
from marl.run_folder import PROMPT_NONE

REPORT_FILE = "report.json"
MARKDOWN_FILE = "report.md"


class Report:
    """
    The aggregated numbers of a results folder, and their markdown and figures.

    :param results: The results folder.
    :param partial: Also use runs that have not finished.
    """

    def __init__(self, results: Path, partial: bool = False) -> None:
        self.results = results
        self.plan = load_plan(results)
        self.profile = self.plan.profile
        self.partial = partial
        self.runs = load_runs(results, self.plan, partial)
        self.random = random_baselines(results, self.profile.all_tasks, self.profile.random_episodes)
        self.heuristic = heuristic_baselines(results, self.profile.all_tasks, self.profile.random_episodes)
        summary_path = results / SUMMARY_FILE
        self.summary = json.loads(summary_path.read_text()) if summary_path.is_file() else None
        collaborative_path = results / COLLABORATIVE_FILE
        self.collaborative: dict[str, Any] = (
            json.loads(collaborative_path.read_text()) if collaborative_path.is_file() else {}
        )
        #: The tasks whose runs logged a win rate (SMAX), in the profile's order.
        self.win_rate_tasks = [
            task
            for task in self.profile.all_tasks
            if any(run.spec.task == task and run.column_curve(WIN_RATE) is not None for run in self.runs.values())
        ]
        self.methods = [
            (task, algo, prompt)
            for task in self.profile.all_tasks
            for algo in self.profile.grid_of(task)[0]
            for prompt in self.prompts_of(task)
        ]

    def prompts_of(self, task: str) -> list[str]:
        """:return: The prompt modes run on ``task``, in the paper's column order."""
        return sorted(self.profile.grid_of(task)[1], key=PROMPT_ORDER.index)

    def tasks_of(self, algo: str) -> list[str]:
        """:return: The tasks ``algo`` runs on (the main grid's or the single-agent comparison's)."""
        return [task for task in self.profile.all_tasks if algo in self.profile.grid_of(task)[0]]

    # -- per method ------------------------------------------------------------------------------------

    def method_runs(self, task: str, algo: str, prompt: str) -> list[RunData]:
        """:return: The runs (seeds) of a main-grid method that have results (none if the grid has no such method,
        e.g. no plain runs)."""
        return [self.runs[i] for i in self.plan.methods.get(method_key(task, algo, prompt), ()) if i in self.runs]

    def eval_curve(self, runs: Sequence[RunData]) -> SeedCurve | None:
        """:return: Seed mean ± std of the greedy evaluation return."""
        return seed_curve([run.eval_curve for run in runs])

    def checkpoint_curve(self, runs: Sequence[RunData], key: str) -> SeedCurve | None:
        """
        :param runs: Seeds of one prompted method.
        :param key: ``"collaborative"``, ``"utility"`` or ``"prompted_ratio"`` of ``collaborative.json``.
        :return: Seed mean ± std at the checkpoints evaluated by ``benchmarks/collaborative.py``.
        """
        curves = []
        for run in runs:
            rows = self.collaborative.get(run.spec.run_id)
            if rows is not None and rows["steps"]:
                x, y = np.asarray(rows["steps"], dtype=float), np.asarray(rows[key], dtype=float)
                curves.append(RunCurve(run.eval_curve.folder, run.eval_curve.config, x, y))
        return seed_curve(curves)

    def threshold(self, task: str, algo: str) -> float | None:
        """:return: The steps-to-threshold target of ``algo`` on ``task``, ``None`` if undefined."""
        curve = self.eval_curve(self.method_runs(task, algo, PROMPT_NONE))
        if curve is None:
            return None
        return threshold_return(self.random[task]["mean"], float(curve.mean[-1]), float(curve.std[-1]))

    def seconds_per_1k(self, runs: Sequence[RunData], cpu: bool = False) -> tuple[float, float] | None:
        """:return: Mean ± std over seeds of wall-clock (or CPU) seconds per 1000 env steps."""
        seconds = [(run.cpu_s if cpu else run.wall_s, run.steps_trained) for run in runs]
        return mean_std(np.array([s / n * 1000 for s, n in seconds if s and n > 0]))

    def diagnostic(self, runs: Sequence[RunData], column: str, how: str) -> tuple[float, float] | None:
        """
        :param runs: Seeds of one method.
        :param column: A ``progress.csv`` column.
        :param how: ``"mean"`` (over the run's rows) or ``"final"`` (the last row).
        :return: Mean ± std over seeds.
        """
        values = []
        for run in runs:
            curve = run.column_curve(column)
            if curve is not None:
                values.append(curve.returns.mean() if how == "mean" else curve.returns[-1])
        return mean_std(np.array(values))

    # -- output ------------------------------------------------------------------------------------------

    def write(self, out: Path | None = None, scaling: Path | None = None) -> dict[str, Any]:
        """
        Write the markdown report, its figures (next to it, named after the profile) and ``report.json``.

        :param out: The markdown file (default: ``report.md`` in the results folder).
        :param scaling: A ``benchmarks/scaling.py`` output folder to include as its own section.
        :return: The aggregated numbers (the content of ``report.json``).
        """
        out = self.results / MARKDOWN_FILE if out is None else out
        out.parent.mkdir(parents=True, exist_ok=True)
        name = self.profile.name
        figures = {
            "eval": out.parent / f"{name}_eval.png",
            "train": out.parent / f"{name}_train_return.png",
            "ratio": out.parent / f"{name}_prompt_ratio.png",
            "ablations": out.parent / f"{name}_ablations.png",
            "collaborative": out.parent / f"{name}_collaborative.png",
            "win_rate": out.parent / f"{name}_win_rate.png",
        }
        drawn = {
            "eval": plot_methods(
                self,
                figures["eval"],
                None,
                "greedy evaluation return",
                "Greedy evaluation return (utility policy only)",
            ),
            "train": plot_methods(
                self,
                figures["train"],
                TRAIN_RETURN,
                "training-episode return",
                "Training-episode return (ε-greedy + predictor; not the evaluation)",
            ),
            "ratio": plot_methods(
                self, figures["ratio"], PROMPT_RATIO, "prompted-step ratio", "Prompted-step ratio (paper Fig. 9)", True
            ),
            "ablations": plot_ablations(self, figures["ablations"]),
            "collaborative": plot_collaborative(self, figures["collaborative"]),
            "win_rate": bool(self.win_rate_tasks)
            and plot_methods(
                self, figures["win_rate"], WIN_RATE, "win rate", "Greedy evaluation win rate", tasks=self.win_rate_tasks
            ),
        }
        thresholds = threshold_rows(self)
        wall_md, wall_rows = wall_table(self)
        diag_md, diag_rows = diagnostics_table(self)
        ablations = {a.name: ablation_section(self, a.name) for a in self.profile.ablations}
        collaborative_md, collaborative_rows = collaborative_table(self)
        reference_md, reference_rows = reference_table(self)
        text = self._markdown(out, figures, drawn, thresholds, wall_md, diag_md, diag_rows, ablations, reference_md)
        if collaborative_rows:
            text += "\n" + self._collaborative_markdown(figures, collaborative_md)
        if scaling is not None:
            text += "\n" + scaling_section(scaling, out.parent / f"{name}_scaling.png")
        out.write_text(text)
        data = {
            "profile": self.profile.to_dict(),
            "runs_planned": len(self.plan.runs),
            "runs_used": len(self.runs),
            "partial": self.partial,
            "random_policy": self.random,
            **({"heuristic_policy": self.heuristic, "heuristic_share": reference_rows} if self.heuristic else {}),
            "methods": {
                method_key(task, algo, prompt): self._method_summary(task, algo, prompt)
                for task, algo, prompt in self.methods
            },
            "steps_to_threshold": thresholds,
            "wall_clock": wall_rows,
            "prompting": diag_rows,
            "ablations": {name: rows for name, (_, rows) in ablations.items()},
            "collaborative": collaborative_rows,
            "grid": self.summary,
        }
        (self.results / REPORT_FILE).write_text(json.dumps(data, indent=1, default=_jsonable) + "\n")
        return data

    def _single_agent_note(self) -> str:
        grid = self.profile.single_agent
        if grid is None:
            return ""
        algos, seeds = ", ".join(a.upper() for a in grid.algos), ", ".join(map(str, grid.seeds))
        return (
            f"Single-agent comparison (the paper's DRQN vs PromptedDRQN): {algos} {TIMES} {'/'.join(grid.prompts)} "
            f"on {', '.join(grid.tasks)}, seeds {seeds}, same "
            "budget and evaluation schedule, evaluated by SB3's `EvalCallback` (greedy, the same episode seeds at "
            "every evaluation); its rows appear in every table below.\n"
        )

    def _collaborative_markdown(self, figures: dict[str, Path], table: str) -> str:
        command = f"python benchmarks/collaborative.py --results {_display(self.results)}"
        episodes = "/".join(map(str, sorted({rows["episodes"] for rows in self.collaborative.values()})))
        return "\n".join(
            [
                "## Collaborative controller (a second figure, not the evaluation)\n",
                f"From `{command}`: every checkpoint of each prompted run, evaluated greedily on the run's own "
                f"evaluation seeds ({episodes} episodes) with the controller that acts in prompted "
                "training: the contextual predictor until the switch fires, then the utility network. The tables "
                "and thresholds above use the utility network alone; this is only what the paper's learning "
                "curves may have shown. Cells: collaborative (utility alone at the same checkpoint); the last "
                "column is the share of evaluation steps the predictor drove at the last checkpoint.\n",
                f"![collaborative controller]({figures['collaborative'].name})\n",
                table + "\n",
            ]
        )

    def _method_summary(self, task: str, algo: str, prompt: str) -> dict[str, Any]:
        runs = self.method_runs(task, algo, prompt)
        evaluation = self.eval_curve(runs)
        train = seed_curve([r.column_curve(TRAIN_RETURN) for r in runs])
        ratio = seed_curve([r.column_curve(PROMPT_RATIO) for r in runs])
        summary: dict[str, Any] = {
            "seeds": [r.spec.seed for r in runs],
            "eval_at": {
                str(s): mean_std(values_at([r.eval_curve for r in runs], s)) for s in self.profile.report_steps
            },
            "eval_curve": None if evaluation is None else evaluation.to_dict(),
            "train_return_curve": None if train is None else train.to_dict(),
            "prompt_ratio_curve": None if ratio is None else ratio.to_dict(),
        }
        if task in self.win_rate_tasks:
            wins = [curve for curve in (r.column_curve(WIN_RATE) for r in runs) if curve is not None]
            won = seed_curve(wins)
            summary["win_rate_at"] = {str(s): mean_std(values_at(wins, s)) for s in self.profile.report_steps}
            summary["win_rate_curve"] = None if won is None else won.to_dict()
        return summary

    def _markdown(
        self,
        out: Path,
        figures: dict[str, Path],
        drawn: dict[str, bool],
        thresholds: list[dict[str, Any]],
        wall_md: str,
        diag_md: str,
        diag_rows: list[dict[str, Any]],
        ablations: dict[str, tuple[str, list[dict[str, Any]]]],
        reference_md: str,
    ) -> str:
        profile = self.profile
        complete = sum(run.complete for run in self.runs.values())
        seeds = ", ".join(map(str, profile.seeds))
        default_out = out.resolve() == (self.results / MARKDOWN_FILE).resolve()
        out_option = "" if default_out else f" --out {_display(out)}"

        def image(key: str, alt: str) -> str:
            return f"![{alt}]({figures[key].name})\n" if drawn[key] else f"_({alt}: no data yet)_\n"

        grid_time = ""
        invocations = [] if self.summary is None else self.summary.get("invocations", [])
        if invocations and self.summary is not None:
            jobs = sorted({inv["jobs"] for inv in invocations})
            loads = [inv["load_at_start"] for inv in invocations if "load_at_start" in inv]
            grid_time = (
                f" The grid took {self.summary['total_wall_s'] / 3600:.2f} h of wall-clock over {len(invocations)} "
                f"invocation(s) with --jobs {'/'.join(map(str, jobs))}"
                + (f" on {invocations[-1]['cpus']} CPUs" if "cpus" in invocations[-1] else "")
                + (f" (1-min load average at start: {', '.join(f'{x:.1f}' for x in loads)})" if loads else "")
                + "."
            )
        parts = [
            f"# Results: the `{profile.name}` profile\n",
            f"Generated by `marl report {_display(self.results)}{out_option}` from runs of "
            f"`marl bench --profile {profile.name} --results {_display(self.results)}` "
            f"(profile `zoo_configs/profiles/{profile.name}.yml`).\n",
            f"{complete} of {len(self.plan.runs)} planned runs are complete"
            + (f", {len(self.runs) - complete} more are used as they stand (--partial)" if self.partial else "")
            + f". Every run: {format_steps(profile.budget)} env steps, seeds {seeds} (main grid), greedy evaluation of "
            f"the utility policy (no predictor) every {format_steps(profile.eval_freq)} steps on separate eval envs, "
            f"{profile.eval_episodes} episodes per point; plain and prompted runs share every hyperparameter of "
            f"`zoo_configs/{profile.conf + '/' if profile.conf else ''}<algo>.yml`.{grid_time}\n",
            self._single_agent_note(),
            "Mean ± std over seeds. The random policy's return is measured here "
            f"({profile.random_episodes} uniform-random episodes per task, `{RANDOM_FILE}`).\n",
        ]
        if self.heuristic:
            parts.append(
                f"Where a task's family has one, the heuristic policy (a hand-written upper reference, `marl eval "
                f"--policy heuristic`) plays the same episodes (`{HEURISTIC_FILE}`); it is drawn as a dashed line.\n"
            )
        parts += ["## Greedy evaluation return\n", image("eval", "greedy evaluation return, mean ± std over seeds")]
        for number, algo in enumerate(profile.all_algos, start=1):
            parts.append(
                f"**Table {number}: {algo.upper()}**, evaluation return at fixed steps (best per row in bold)\n"
            )
            parts.append(return_table(self, algo) + "\n")
        if reference_md:
            parts.append(
                f"**Table {len(profile.all_algos) + 1}: from random to the heuristic**, final evaluation return, "
                "in brackets how far it is from the random policy's return (0 %) to the heuristic's (100 %), and "
                "the largest fall of a seed's final return below its own best evaluation, in the same units\n"
            )
            parts.append(reference_md + "\n")
        if self.win_rate_tasks:
            parts += [
                "## Win rate\n",
                f"`{WIN_RATE}`: the share of the greedy evaluation episodes won, logged beside the return where a "
                f"task reports wins ({', '.join(self.win_rate_tasks)}).\n",
                image("win_rate", "greedy evaluation win rate, mean ± std over seeds"),
            ]
            for algo in profile.all_algos:
                if any(task in self.win_rate_tasks for task in self.tasks_of(algo)):
                    parts.append(f"**{algo.upper()}**, evaluation win rate at fixed steps\n")
                    parts.append(return_table(self, algo, WIN_RATE, only=self.win_rate_tasks) + "\n")
        parts += [
            "## Steps to threshold\n",
            f"Threshold: {THRESHOLD_FRACTION:.0%} of the way from the random policy's return to the plain learner's "
            "final evaluation return (seed mean); steps: the first evaluation at which the seed-mean return reaches "
            "it; speed-up: plain steps / prompted steps.\n",
            threshold_table(self, thresholds) + "\n",
            "## What came out\n",
            findings(self, thresholds, diag_rows) + "\n",
            "## Training-episode return (not the evaluation)\n",
            f"`{TRAIN_RETURN}`: the mean return of the last 100 training episodes, played ε-greedily and, for "
            "prompted runs, partly by the predictor. Shown so it can be compared with the evaluation above, which "
            "is the measure of the learned policy.\n",
            image("train", "training-episode return"),
        ]
        for algo in profile.all_algos:
            parts.append(f"**{algo.upper()}**, training-episode return at fixed steps\n")
            parts.append(return_table(self, algo, TRAIN_RETURN) + "\n")
        parts += [
            "## Cost\n",
            "Wall-clock and CPU time of each `marl train` process (start-up, evaluations and checkpoints included) "
            "per 1000 env steps; overhead: prompted / plain of the same algorithm. The runs shared the machine's "
            "cores with the grid's other jobs (and any other load), which inflates wall-clock but not CPU time.\n",
            wall_md + "\n",
            "## Prompting diagnostics\n",
            image("ratio", "prompted-step ratio over training"),
            "Prompted-step ratio: steps driven by the predictor / episode length, mean of the last 100 training "
            "episodes as logged (mean over the run's log rows, at each report step, and the final value; the "
            "paper's Fig. 9 plots it as the relay-step ratio); relay step: the step at "
            "which the utility network took over; tree nodes (for the pool: trajectories kept); predictor action "
            "accuracy on its last training routes.\n",
            diag_md + "\n",
        ]
        if ablations:
            parts += ["## Ablations\n", image("ablations", "ablations, greedy evaluation return")]
            parts += [section + "\n" for section, _ in ablations.values()]
        return "\n".join(parts)


def scaling_section(folder: Path, figure_path: Path) -> str:
    """
    The agent-scaling section: the tables of ``benchmarks/scaling.py`` and a figure of cost against N.

    :param folder: Its output folder (``scaling.json``, ``scaling.md``).
    :param figure_path: PNG to write.
    :return: Markdown.
    """
    json_path, md_path = folder / "scaling.json", folder / "scaling.md"
    if not json_path.is_file() or not md_path.is_file():
        raise FileNotFoundError(
            f"{folder} has no scaling.json and scaling.md: run benchmarks/scaling.py --out {folder}"
        )
    rows = [row for row in json.loads(json_path.read_text())["rows"] if "error" not in row]
    plot_scaling(rows, figure_path)
    command = f"python benchmarks/scaling.py --out {_display(folder)}"
    return (
        "## Agent scaling: cost per step (short runs)\n\n"
        f"From `{command}`: short runs that measure what each N costs; their returns show what each N reaches "
        "within its budget, not a converged policy (the `scaling` profile trains to the paper's 1M steps)."
        f"\n\n![agent scaling]({figure_path.name})\n\n{md_path.read_text()}"
    )


def _display(path: Path) -> str:
    """:return: The path relative to the working directory when it is below it (no machine paths in docs)."""
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return path.name


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON-serialisable: {value!r}")
