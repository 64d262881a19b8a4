"""Reproduce the paper's experiments end to end: train at many horizons, evaluate uncapped.

Schmidgall & Hays train plastic ANNs (Oja, ABCD) and plastic SNNs (rate Oja, STDP) on
CartPole at horizons 100 ... 3000 and report the mean uncapped lifespan against the
horizon (Figures 2-3, A = 14.78 for feedforward ABCD); and ABCD ANN / rate-ABCD SNN on the
Ant at horizons 250, 500, 1000 (Figures 6-7, cumulative reward over time).

A *cell* is one (agent kind, topology, horizon, training seed): train with ES
(:func:`timegen.baselines.training.train_agent`, in-process), then evaluate the trained
mean parameters θ for ``episodes`` uncapped lifetimes. Cells are independent jobs spread
over the executor (:mod:`timegen.jobs`); a finished cell leaves ``cells/<cell>.csv`` and is
skipped when the command is run again, an interrupted one resumes its ES run. The ES
settings of a grid are an :class:`~timegen.baselines.es.ESHyperParams`
(:data:`~timegen.baselines.training.RECIPE` unless the grid says otherwise).

:func:`run_experiment` reports its silent phases through ``say`` (one line before the cells,
whose first run compiles the kernels, and one before the tables and figures, whose bootstrap
intervals take a while); its wall time covers everything up to the report.
"""

from __future__ import annotations

import json
import math
import platform
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm.auto import tqdm

from timegen import metrics, plots
from timegen.baselines.checkpoint import load_checkpoint
from timegen.baselines.es import ESHyperParams
from timegen.baselines.training import RECIPE, TrainConfig, train_agent
from timegen.evaluate import evaluate
from timegen.jobs import iter_jobs
from timegen.lifetimes import make_table, read_table, write_table
from timegen.protocol import EVAL_SEED


@dataclass(frozen=True)
class Experiment:
    """One experiment grid and its ES and evaluation settings."""

    name: str
    env_id: str
    kinds: tuple[str, ...]
    topologies: tuple[str, ...]
    horizons: tuple[int, ...]
    seeds: tuple[int, ...]
    generations: int
    episodes: int
    """Uncapped lifetimes per trained agent."""
    max_lifetime: int
    es: ESHyperParams = RECIPE
    """The ES settings of every cell (population, σ, α, sampling, shaping, optimizer)."""
    neuron: str = "lif"
    train_episodes: int = 1
    shipped: bool = False
    """Evaluate the checkpoints shipped in ``timegen/baselines/checkpoints`` instead of
    training (what the README's Quickstart runs)."""

    def cells(self) -> list[Cell]:
        """Every (kind, topology, horizon, seed) of the grid."""
        return [
            Cell(self, kind, topology, horizon, seed)
            for kind in self.kinds
            for topology in self.topologies
            for horizon in self.horizons
            for seed in self.seeds
        ]


@dataclass(frozen=True)
class Cell:
    """One training run and its evaluation."""

    experiment: Experiment
    kind: str
    topology: str
    horizon: int
    seed: int

    @property
    def agent(self) -> str:
        """The agent's name in the lifetimes table, e.g. ``ann-oja-ff``."""
        return f"{self.kind}-{self.topology}"

    @property
    def name(self) -> str:
        """The cell's file stem, e.g. ``ann-oja-ff-h400-s1``."""
        return f"{self.agent}-h{self.horizon}-s{self.seed}"


CARTPOLE = Experiment(
    name="cartpole",
    env_id="timegen/CartPole-v1",
    kinds=("ann-oja", "ann-abcd", "snn-oja", "snn-stdp"),
    topologies=("ff", "rnn"),
    horizons=(100, 200, 400, 800, 1600, 3000),
    seeds=(0, 1, 2),
    generations=100,
    episodes=2,
    max_lifetime=10_000_000,
)
CARTPOLE_QUICK = replace(
    CARTPOLE,
    topologies=("ff",),
    horizons=(100, 400),
    seeds=(0,),
    generations=60,
    episodes=2,
    max_lifetime=100_000,
    es=replace(RECIPE, population=32),
)
CARTPOLE_SHIPPED = replace(CARTPOLE, episodes=2, max_lifetime=100_000, shipped=True)
ANT = Experiment(
    name="ant",
    env_id="timegen/Ant-v5",
    kinds=("ann-abcd", "snn-abcd"),
    topologies=("ff",),
    horizons=(250, 500, 1000),
    seeds=(0,),
    generations=12,
    episodes=1,
    max_lifetime=10_000,
    es=replace(RECIPE, population=32, sigma=0.05),
)
ANT_QUICK = replace(
    ANT,
    horizons=(20, 40),
    generations=2,
    episodes=1,
    max_lifetime=200,
    es=replace(ANT.es, population=8),
)
EXPERIMENTS = {
    ("cartpole", False): CARTPOLE,
    ("cartpole", True): CARTPOLE_QUICK,
    ("ant", False): ANT,
    ("ant", True): ANT_QUICK,
}


def shipped_checkpoints() -> Path:
    """Where the reference checkpoints of the full CartPole run are installed."""
    return Path(__file__).resolve().parent / "checkpoints"


RULE_PANELS = {
    "cartpole": {
        "fig_ann_ff.png": {"ANN Oja (ff)": ["ann-oja-ff"], "ANN ABCD (ff)": ["ann-abcd-ff"]},
        "fig_ann_rnn.png": {"ANN Oja (rnn)": ["ann-oja-rnn"], "ANN ABCD (rnn)": ["ann-abcd-rnn"]},
        "fig_snn_ff.png": {"SNN Oja (ff)": ["snn-oja-ff"], "SNN STDP (ff)": ["snn-stdp-ff"]},
        "fig_snn_rnn.png": {"SNN Oja (rnn)": ["snn-oja-rnn"], "SNN STDP (rnn)": ["snn-stdp-rnn"]},
    },
    "ant": {
        "fig_ant.png": {"ANN ABCD (ff)": ["ann-abcd-ff"], "SNN rate-ABCD (ff)": ["snn-abcd-ff"]},
    },
}


def run_cell(job: tuple[Cell, str]) -> dict[str, Any]:
    """Train one cell (resuming an interrupted run) and evaluate it; returns its timings."""
    cell, out_text = job
    out = Path(out_text)
    exp = cell.experiment
    run_dir = out / "runs" / cell.name
    config = TrainConfig(
        agent=cell.kind,
        env=exp.env_id,
        horizon=cell.horizon,
        topology=cell.topology,
        neuron=exp.neuron,
        generations=exp.generations,
        seed=cell.seed,
        episodes=exp.train_episodes,
        es=exp.es,
    )
    start = time.perf_counter()
    if exp.shipped:
        checkpoint = shipped_checkpoints() / f"{cell.name}.npz"
    else:
        resume = (run_dir / "run.json").exists()
        train_agent(config, run_dir, executor="serial", resume=resume)
        checkpoint = out / "checkpoints" / f"{cell.name}.npz"
        checkpoint.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(run_dir / "agent_mean.npz", checkpoint)
    trained = time.perf_counter()
    agent = load_checkpoint(checkpoint).make_agent()
    table = evaluate(
        agent,
        exp.env_id,
        cell.horizon,
        episodes=exp.episodes,
        seed=EVAL_SEED,
        max_lifetime=exp.max_lifetime,
        name=cell.agent,
        run=cell.seed,
    )
    (out / "cells").mkdir(parents=True, exist_ok=True)
    write_table(table, out / "cells" / f"{cell.name}.csv")
    timing = {
        "cell": cell.name,
        "train_seconds": trained - start,
        "eval_seconds": time.perf_counter() - trained,
        "final_mean_fitness": (
            math.nan if exp.shipped else float(pd.read_csv(run_dir / "log.csv")["mean"].iloc[-1])
        ),
    }
    (out / "cells" / f"{cell.name}.json").write_text(json.dumps(timing))
    return timing


def _quiet(line: str) -> None:
    """The default ``say``: print nothing."""


def run_experiment(
    exp: Experiment,
    out: Path,
    executor: str = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    say: Callable[[str], None] = _quiet,
    start: float | None = None,
) -> dict[str, Any]:
    """Run every unfinished cell, then write tables and figures; returns the report dict.

    ``say(line)`` announces the phases that show no progress. ``start``: the
    ``time.perf_counter()`` the report's wall time counts from (default: now).
    """
    start = time.perf_counter() if start is None else start
    out.mkdir(parents=True, exist_ok=True)
    (out / "cells").mkdir(exist_ok=True)
    (out / "experiment.json").write_text(json.dumps(asdict(exp), indent=2) + "\n")
    cells = exp.cells()
    todo = [c for c in cells if not (out / "cells" / f"{c.name}.csv").exists()]
    if todo:
        done = len(cells) - len(todo)
        say(
            f"running {len(todo)} of {len(cells)} cells ({executor} executor); the first run "
            f"after installing compiles the kernels first (~40 s at {done}/{len(cells)})..."
        )
    jobs = [(cell, str(out)) for cell in todo]
    bar = tqdm(total=len(cells), initial=len(cells) - len(todo), unit="cell", disable=not progress)
    with bar:
        for _, timing in iter_jobs(executor, run_cell, jobs, workers, address):
            fitness = timing["final_mean_fitness"]  # NaN for shipped cells: nothing trained
            trained = "" if math.isnan(fitness) else f" fitness {fitness:.0f}"
            bar.set_postfix_str(f"{timing['cell']}{trained}")
            bar.update(1)
    say("summarising: the lifetimes table, bootstrap confidence intervals and figures...")
    return write_outputs(exp, out, start)


def write_outputs(exp: Experiment, out: Path, start: float) -> dict[str, Any]:
    """Gather the cells into the lifetimes table, results tables, figures and report (whose
    wall time runs from ``start``, a ``time.perf_counter()``, to the figures written)."""
    tables = [read_table(out / "cells" / f"{c.name}.csv") for c in exp.cells()]
    table = pd.concat(tables, ignore_index=True) if tables else make_table([])
    write_table(table, out / "lifetimes.csv")
    timings = [json.loads((out / "cells" / f"{c.name}.json").read_text()) for c in exp.cells()]
    report: dict[str, Any] = {
        "experiment": exp.name,
        "settings": asdict(exp),
        "cpu_seconds_train": sum(t["train_seconds"] for t in timings),
        "cpu_seconds_eval": sum(t["eval_seconds"] for t in timings),
        "python": platform.python_version(),
    }
    if exp.env_id.endswith("CartPole-v1"):
        by_h = metrics.lifespan_by_horizon(table)
        regression = metrics.horizon_regression(table)
        by_h.to_csv(out / "results_by_horizon.csv", index=False)
        regression.to_csv(out / "regression.csv", index=False)
        kind = "lifespan"
        report["regression"] = regression.to_dict("records")
    else:
        by_h = metrics.reward_by_horizon(table)
        by_h.to_csv(out / "results_by_horizon.csv", index=False)
        kind = "reward"
    report["by_horizon"] = by_h.to_dict("records")
    for filename, groups in RULE_PANELS[exp.name].items():
        plots.panels(table, groups, out / filename, kind)
    report["wall_seconds_this_invocation"] = time.perf_counter() - start
    (out / "report.json").write_text(json.dumps(report, indent=2, default=str) + "\n")
    return report


def format_report(report: dict[str, Any]) -> str:
    """The results as a short text table."""
    lines = []
    for row in report["by_horizon"]:
        if "mean_lifespan" in row:
            lines.append(
                f"{row['agent']:>14} H={row['horizon']:>5}  mean uncapped lifespan "
                f"{row['mean_lifespan']:>12,.0f} [{row['mean_lifespan_low']:,.0f}, "
                f"{row['mean_lifespan_high']:,.0f}]  indefinite {row['indefinite_fraction']:.0%}"
            )
        else:
            lines.append(
                f"{row['agent']:>14} H={row['horizon']:>5}  reward/step in H "
                f"{row['reward_rate_within_h']:8.3f}  retention 2H {row['retention_2']:6.2f}"
                f"  5H {row['retention_5']:6.2f}  10H {row['retention_10']:6.2f}"
            )
    for fit in report.get("regression", []):
        lines.append(
            f"{fit['agent']:>14} mean lifespan = {fit['A']:.2f}·H + {fit['B']:.0f}  "
            f"(A 95% CI [{fit['A_low']:.2f}, {fit['A_high']:.2f}], R² {fit['r2']:.2f})"
        )
    lines.append(
        f"wall time {report['wall_seconds_this_invocation']:.0f} s "
        f"(train {report['cpu_seconds_train']:.0f} s, evaluate {report['cpu_seconds_eval']:.0f} s"
        " summed over cells)"
    )
    return "\n".join(lines)


def ship(out: Path, checkpoints: Path, submissions: Path, command: str) -> list[Path]:
    """Copy a finished full run's checkpoints into the package and enter them as submissions.

    Writes ``checkpoints/<cell>.npz``, ``checkpoints/MANIFEST.json`` (the command, the
    experiment settings and every file's cell) and one ``submissions/<agent>.toml`` per
    (kind, topology) listing its checkpoints per training horizon.
    """
    exp_settings = json.loads((out / "experiment.json").read_text())
    checkpoints.mkdir(parents=True, exist_ok=True)
    submissions.mkdir(parents=True, exist_ok=True)
    cells = CARTPOLE.cells()
    for cell in cells:
        shutil.copyfile(out / "checkpoints" / f"{cell.name}.npz", checkpoints / f"{cell.name}.npz")
    manifest = {
        "command": command,
        "experiment": exp_settings,
        "files": {f"{c.name}.npz": asdict(c) | {"experiment": exp_settings["name"]} for c in cells},
    }
    (checkpoints / "MANIFEST.json").write_text(json.dumps(manifest, indent=2, default=str) + "\n")
    written = []
    relative = Path("..", "..", *checkpoints.parts[-2:])
    for kind in CARTPOLE.kinds:
        for topology in CARTPOLE.topologies:
            agent = f"{kind}-{topology}"
            lines = [
                f'name = "{agent}"',
                'authors = ["timegen reference agents"]',
                f'env_id = "{CARTPOLE.env_id}"',
                f'description = "Reference {kind} ({topology}), trained by '
                f'`{command}` (seeds {", ".join(map(str, CARTPOLE.seeds))})"',
                "",
                "[agent]",
                f'kind = "{kind}"',
                f'topology = "{topology}"',
                "",
                "[checkpoints]",
            ]
            for horizon in CARTPOLE.horizons:
                files = ", ".join(
                    f'"{relative / f"{agent}-h{horizon}-s{seed}.npz"}"' for seed in CARTPOLE.seeds
                )
                lines.append(f'"{horizon}" = [{files}]')
            path = submissions / f"{agent}.toml"
            path.write_text("\n".join(lines) + "\n")
            written.append(path)
    return written
