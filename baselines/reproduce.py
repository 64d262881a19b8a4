"""Reproduce the paper's experiments end to end: train at many horizons, evaluate uncapped.

Schmidgall & Hays train plastic ANNs (Oja, ABCD) and plastic SNNs (rate Oja, STDP) on
CartPole at horizons 100 ... 3000 and report the mean uncapped lifespan against the
horizon (Figures 2-3, A = 14.78 for feedforward ABCD); and ABCD ANN / rate-ABCD SNN on the
Ant at horizons 250, 500, 1000 (Figures 6-7, cumulative reward over time).

A *cell* is one (agent kind, topology, horizon, training seed): train with ES
(:func:`timegen.baselines.agent_training.train_agent`, in-process) until the population's mean
fitness reaches ``stop_at``·H in ``patience`` consecutive generations or ``generations`` have
run, then evaluate it three ways (:data:`EVALUATIONS`), each for ``episodes`` uncapped
lifetimes on the same seeds: the trained mean parameters θ (the headline,
``cells/<cell>.csv``), the frozen twin of that θ (plasticity rates 0, capped at
``frozen_max_lifetime``; ``cells/<cell>-frozen.csv``) and the best candidate θ ES kept
(``agent_best.npz``; ``cells/<cell>-best.csv``). Every cell records whether it reached H and
after how many generations (``cells.csv``); cells that did not are kept and shown, but the
horizon regression and the verdicts (:mod:`timegen.baselines.verdicts`) use only those that
did. Beside the cells, the yardsticks (:mod:`timegen.baselines.yardsticks`: random and
constant actions) live ``yardstick_episodes`` independent lifetimes at every horizon.

Cells are independent jobs spread over the executor (:mod:`timegen.jobs`). Results are
append-only: a cell is done when all its files exist (a missing best checkpoint is said and
skipped), a rerun evaluates only what is missing (an interrupted training resumes its ES
run; a trained one is not trained again). The ES settings of a grid are an
:class:`~timegen.baselines.es.ESHyperParams` (:data:`~timegen.baselines.training.RECIPE`
unless the grid says otherwise).

Beside timegen's own grids, named setups (:data:`SETUPS`) change what the paper leaves open:
Najarro & Risi's for the Ant, and on CartPole the sensitivity setups of
:mod:`timegen.baselines.setups` (budget, plasticity scale, rule form), each in its own run folder.

Outputs: ``lifetimes.csv`` (the plastic mean θ and the yardsticks), ``lifetimes_frozen.csv``
and ``lifetimes_best.csv`` (same columns and agent names, so every metric applies to each),
``plasticity.csv`` / ``.md`` (plastic vs frozen) and ``best.csv`` / ``.md`` (best vs mean),
:mod:`timegen.baselines.controls`, beside the results, regression, verdicts and figures.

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
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import MISSING, asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm.auto import tqdm

from timegen import metrics, plots
from timegen.baselines import controls, najarro_risi, verdicts
from timegen.baselines.agent_training import AGENT_FILES, TrainConfig, train_agent
from timegen.baselines.agents import PlasticAgent, is_spiking
from timegen.baselines.checkpoint import load_checkpoint
from timegen.baselines.es import ESHyperParams
from timegen.baselines.parameters import RATE_SCALE
from timegen.baselines.snn_screen import TODAY, FrontEnd, reference_front_end
from timegen.baselines.training import RECIPE
from timegen.baselines.yardsticks import BASELINE_AGENTS, run_yardstick, yardstick_file
from timegen.evaluate import evaluate
from timegen.files import write_atomic
from timegen.jobs import iter_jobs
from timegen.lifetimes import make_table, read_table, write_table
from timegen.protocol import EVAL_SEED
from timegen.provenance import source_commit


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
    stop_at: float = 0.95
    """Train a cell until the population's mean fitness reaches this fraction of H (lifespan
    tasks; 0: always ``generations``)..."""
    patience: int = 3
    """... in this many consecutive generations; a cell that does so *reached H*."""
    extensions: tuple[str, ...] = ()
    """Kinds of ``kinds`` the paper does not run in this experiment (shown as extensions;
    no verdict reads them)."""
    stands_for: tuple[tuple[str, str], ...] = ()
    """``(kind, paper kind)`` pairs: a kind of this grid that plays a paper kind's part in the
    verdicts (a rule-form setup's ``snn-oja-printed`` judged as claim 2's ``snn-oja``)."""
    shipped: bool = False
    """Evaluate the checkpoints shipped in ``timegen/baselines/checkpoints`` instead of
    training (what the README's Quickstart runs)."""
    frozen_max_lifetime: int | None = None
    """Cap of the frozen twins' lifetimes (None: ``max_lifetime``; never above it,
    :attr:`frozen_cap`). The full CartPole grid caps them at 10⁶: frozen ANNs balance to any
    cap, and 144 cells × 5 lifetimes of 10⁷ steps would take hours on 2 cores."""
    hidden: tuple[int, ...] = (32, 32)
    """Hidden layer sizes of every agent."""
    fitness_l2: float = 0.0
    """Fitness penalty λ of training: ES ranks ``f_i − λ·mean_j(θ_ij²)``
    (:class:`~timegen.baselines.najarro_risi.PenalisedFitness`; 0: the plain fitness)."""
    yardstick_episodes: int = 20
    """Independent lifetimes of each yardstick (random, constant action) at each horizon:
    20 give a bootstrap CI of their mean that a trained agent can be told apart from, in
    seconds on CartPole and about a minute for the Ant's 10⁴-step static lifetimes."""
    extra_generations: int = 0
    """Generations each cell trains on after it reached H (``TrainConfig.extra_generations``;
    0: it stops there). A cell that does not reach H still stops at ``generations``."""
    rate_scale: float = RATE_SCALE
    """Value of a plasticity rate per unit of θ of every agent (``TrainConfig.rate_scale``)."""
    front_end: FrontEnd | None = None
    """The SNN front end of every SNN cell (encoding, sub-steps, τ_m, input gain; ANN cells
    take none); None: the reference SNN's (``SNNSettings``' defaults, the front end the SNN
    screen's gate chose, :mod:`timegen.baselines.snn_screen`). ``timegen reproduce
    --front-end NAME`` sets any front end of the screen."""

    @property
    def snn_front_end(self) -> FrontEnd:
        """The front end of the SNN cells: ``front_end``, or the reference's when None (what
        ``experiment.json`` records, so that a record keeps its meaning when the reference
        changes)."""
        return self.front_end or reference_front_end()

    @property
    def frozen_cap(self) -> int:
        """The frozen twins' cap: ``frozen_max_lifetime``, at most ``max_lifetime``."""
        return min(self.max_lifetime, self.frozen_max_lifetime or self.max_lifetime)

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


PAPER_KINDS = ("ann-oja", "ann-abcd", "snn-oja", "snn-stdp")
"""The CartPole rules of the paper's grid."""
EXTENSION_KINDS = ("ann-hebbian", "snn-abcd")
"""Rules the paper does not run on CartPole, trained beside its grid as extensions (plain
Hebbian ANN, rate-ABCD SNN); no verdict reads them. (The Ant's rate-ABCD SNN is the
paper's.)"""
CARTPOLE = Experiment(
    name="cartpole",
    env_id="timegen/CartPole-v1",
    kinds=PAPER_KINDS + EXTENSION_KINDS,
    extensions=EXTENSION_KINDS,
    topologies=("ff", "rnn"),
    horizons=(100, 200, 400, 800, 1600, 3000),
    seeds=(0, 1, 2),
    generations=300,  # at most: a cell stops once it reached H
    episodes=5,
    max_lifetime=10_000_000,  # the paper's 10⁷ steps
    frozen_max_lifetime=1_000_000,  # the frozen ANNs balance to any cap: 10⁷ would take hours
)
CARTPOLE_QUICK = replace(
    CARTPOLE,
    kinds=PAPER_KINDS,
    extensions=(),
    topologies=("ff",),
    horizons=(100, 400),
    seeds=(0,),
    generations=60,
    episodes=2,
    max_lifetime=100_000,
    es=replace(RECIPE, population=32),
)
CARTPOLE_SHIPPED = replace(CARTPOLE, episodes=2, max_lifetime=100_000, shipped=True)
"""The Quickstart: the shipped checkpoints of :data:`CARTPOLE`, 2 lifetimes each to 10⁵."""
ANT = Experiment(
    name="ant",
    env_id="timegen/Ant-v5",
    kinds=("ann-abcd", "snn-abcd"),
    topologies=("ff",),
    horizons=(250, 500, 1000),
    seeds=(0,),
    generations=60,  # what fits ~45 min on 2 cores (an SNN step costs ~1 ms: 60·32·1000 steps)
    episodes=2,
    max_lifetime=10_000,  # 10·H for the longest horizon
    es=replace(RECIPE, population=32, sigma=0.05),
    stop_at=0.0,  # a reward task has no best possible fitness: always 60 generations
)
ANT_QUICK = replace(
    ANT,
    horizons=(20, 40),
    generations=2,
    episodes=1,
    max_lifetime=200,
    es=replace(ANT.es, population=8),
)
ANT_NAJARRO_RISI = replace(
    ANT,
    name="ant-najarro-risi",
    kinds=(najarro_risi.KIND, "snn-abcd"),
    hidden=najarro_risi.HIDDEN,
    generations=najarro_risi.GENERATIONS,
    es=najarro_risi.ES,
    fitness_l2=najarro_risi.FITNESS_L2,
)
"""Claim 3 under Najarro & Risi's setup (:mod:`timegen.baselines.najarro_risi`): their
network, random initial weights each lifetime, ES and fitness penalty, 300 generations of
200. Far beyond 2 cores (see its budget estimate); runnable on a Ray cluster."""
ANT_NAJARRO_RISI_QUICK = replace(
    ANT_NAJARRO_RISI,
    horizons=(20, 40),
    generations=2,
    episodes=1,
    max_lifetime=200,
    hidden=(16, 8),
    es=replace(najarro_risi.ES, population=8),
)
EXPERIMENTS = {
    ("cartpole", False): CARTPOLE,
    ("cartpole", True): CARTPOLE_QUICK,
    ("ant", False): ANT,
    ("ant", True): ANT_QUICK,
}
SETUPS = {
    ("ant", najarro_risi.SETUP, False): ANT_NAJARRO_RISI,
    ("ant", najarro_risi.SETUP, True): ANT_NAJARRO_RISI_QUICK,
}
"""Named setups other than timegen's own: (experiment, setup, quick) -> grid."""

ANT_ANN = {ANT_NAJARRO_RISI.name: f"{najarro_risi.KIND}-ff"}
"""The ANN claim 3 judges in an Ant grid whose ANN is not ``ann-abcd-ff``."""


def paper_names(stands_for: Iterable[Sequence[str]], topologies: Iterable[str]) -> dict[str, str]:
    """Agent name -> the paper agent it stands for (``snn-oja-printed-ff`` -> ``snn-oja-ff``)
    for each ``(kind, paper kind)`` of ``stands_for`` (:attr:`Experiment.stands_for`, or as
    ``experiment.json`` records it)."""
    pairs, topologies = list(stands_for), list(topologies)
    return {f"{new}-{t}": f"{old}-{t}" for new, old in pairs for t in topologies}


def in_paper_roles(exp: Experiment, frame: pd.DataFrame | None) -> pd.DataFrame | None:
    """``frame`` with each agent of a :attr:`Experiment.stands_for` kind renamed to the paper
    agent it stands for (:func:`paper_names`), for the verdicts."""
    if frame is None or not exp.stands_for:
        return frame
    return frame.assign(agent=frame["agent"].replace(paper_names(exp.stands_for, exp.topologies)))


def shipped_checkpoints() -> Path:
    """Where the reference checkpoints of the full CartPole run are installed."""
    return Path(__file__).resolve().parent / "checkpoints"


RULE_PANELS = {
    "cartpole": {
        "fig_ann_ff.png": {"ANN Oja (ff)": ["ann-oja-ff"], "ANN ABCD (ff)": ["ann-abcd-ff"]},
        "fig_ann_rnn.png": {"ANN Oja (rnn)": ["ann-oja-rnn"], "ANN ABCD (rnn)": ["ann-abcd-rnn"]},
        "fig_snn_ff.png": {"SNN Oja (ff)": ["snn-oja-ff"], "SNN STDP (ff)": ["snn-stdp-ff"]},
        "fig_snn_rnn.png": {"SNN Oja (rnn)": ["snn-oja-rnn"], "SNN STDP (rnn)": ["snn-stdp-rnn"]},
        "fig_extensions.png": {
            "extension: ANN Hebbian": ["ann-hebbian-ff", "ann-hebbian-rnn"],
            "extension: SNN rate-ABCD": ["snn-abcd-ff", "snn-abcd-rnn"],
        },
    },
    "ant": {
        "fig_ant.png": {"ANN ABCD (ff)": ["ann-abcd-ff"], "SNN rate-ABCD (ff)": ["snn-abcd-ff"]},
    },
    "ant-najarro-risi": {
        "fig_ant.png": {
            "ANN ABCD, random initial weights (ff)": [f"{najarro_risi.KIND}-ff"],
            "SNN rate-ABCD (ff)": ["snn-abcd-ff"],
        },
    },
}


def rule_panels(exp: Experiment) -> dict[str, dict[str, list[str]]]:
    """The figures and panels of ``exp`` (:data:`RULE_PANELS`) that draw at least one of its
    agents, each paper agent replaced by the kind that stands in for it
    (:attr:`Experiment.stands_for`: ``snn-stdp-soft-ff`` in the STDP panel); a grid without
    its own figures (a CartPole setup) draws its env's experiment's."""
    base = "cartpole" if exp.env_id == CARTPOLE.env_id else "ant"
    stand_ins = {old: new for new, old in paper_names(exp.stands_for, exp.topologies).items()}
    agents = {c.agent for c in exp.cells()}
    drawn = {}
    for figure, panel in RULE_PANELS.get(exp.name, RULE_PANELS[base]).items():
        mine = {title: [stand_ins.get(a, a) for a in names] for title, names in panel.items()}
        mine = {title: names for title, names in mine.items() if agents.intersection(names)}
        if mine:
            drawn[figure] = mine
    return drawn


def shipped_training(cell: Cell) -> dict[str, Any]:
    """How a shipped checkpoint was trained, from the checkpoints' ``MANIFEST.json``:
    generations run, when it reached H (None: it did not) and its final mean fitness."""
    manifest = json.loads((shipped_checkpoints() / "MANIFEST.json").read_text())
    entry = manifest["files"].get(f"{cell.name}.npz", {})
    return {
        "generations": entry.get("generations"),
        "reached_at": entry.get("reached_at"),
        "final_mean_fitness": entry.get("final_mean_fitness", math.nan),
    }


EVALUATIONS = {"mean": "", "frozen": "-frozen", "best": "-best"}
"""A cell's evaluations, each with the suffix of its file ``cells/<cell><suffix>.csv``: the
plastic mean θ (the headline), its frozen twin, the plastic best θ."""
LIFETIMES = {
    "mean": "lifetimes.csv",
    "frozen": "lifetimes_frozen.csv",
    "best": "lifetimes_best.csv",
}
"""The lifetimes table of each evaluation in the run folder (the mean's holds the yardsticks
too)."""
CONTROLS = {
    "plasticity": (
        ("plastic", "frozen"),
        "What plasticity does: every trained agent (its mean θ) plastic and as its frozen twin "
        "(plasticity rates 0), on the same seeds. 95 % CIs resample trained agents, then "
        "lifetimes within them; the ratio compares both at the lower of their caps.",
    ),
    "best": (
        ("best", "mean"),
        "The best θ ES evaluated beside the mean θ (the headline), on the same seeds. 95 % "
        "CIs resample trained agents, then lifetimes within them.",
    ),
}
"""The control tables of a run (``<name>.csv``, ``<name>.md``): which evaluations they set
side by side (:func:`timegen.baselines.controls.comparison`) and their caption."""


def cell_file(out: Path, cell: Cell, evaluation: str) -> Path:
    """Where one evaluation of a cell is kept (:data:`EVALUATIONS`)."""
    return out / "cells" / f"{cell.name}{EVALUATIONS[evaluation]}.csv"


def timing_file(out: Path, cell: Cell) -> Path:
    """A cell's training and evaluation record (written once it is trained)."""
    return out / "cells" / f"{cell.name}.json"


def mean_checkpoint(cell: Cell, out: Path) -> Path:
    """The cell's mean θ: the shipped checkpoint, or the run's copy of ES's mean."""
    if cell.experiment.shipped:
        return shipped_checkpoints() / f"{cell.name}.npz"
    return out / "checkpoints" / f"{cell.name}.npz"


def best_checkpoint(cell: Cell, out: Path) -> Path:
    """The cell's best θ: the shipped ``<cell>-best.npz``, or the ES run's
    ``agent_best.npz`` (the best candidate it evaluated)."""
    if cell.experiment.shipped:
        return shipped_checkpoints() / f"{cell.name}-best.npz"
    return out / "runs" / cell.name / AGENT_FILES["best"]


def lacks_best(cell: Cell, out: Path) -> bool:
    """Whether the cell is trained (or shipped) but has no best checkpoint to evaluate."""
    trained = cell.experiment.shipped or timing_file(out, cell).exists()
    return trained and not best_checkpoint(cell, out).exists()


def pending(cell: Cell, out: Path) -> list[str]:
    """The cell's evaluations whose file is missing (:data:`EVALUATIONS`), less the best θ's
    when there is no best checkpoint (:func:`lacks_best`); empty: the cell is done."""
    todo = [e for e in EVALUATIONS if not cell_file(out, cell, e).exists()]
    return [e for e in todo if e != "best" or not lacks_best(cell, out)]


def cell_config(cell: Cell) -> TrainConfig:
    """The cell's training run: its kind, topology, H and seed under the experiment's
    settings, an SNN with the experiment's front end."""
    exp = cell.experiment
    front_end = asdict(exp.snn_front_end) if is_spiking(cell.kind) else {}
    return TrainConfig(
        agent=cell.kind,
        env=exp.env_id,
        horizon=cell.horizon,
        topology=cell.topology,
        neuron=exp.neuron,
        hidden=exp.hidden,
        generations=exp.generations,
        seed=cell.seed,
        episodes=exp.train_episodes,
        stop_at=exp.stop_at,
        patience=exp.patience,
        extra_generations=exp.extra_generations,
        rate_scale=exp.rate_scale,
        es=exp.es,
        **front_end,
    )


def train_cell(cell: Cell, out: Path, commit: str) -> dict[str, Any]:
    """The cell's training record: read back when it was trained before, else trained now
    (resuming an interrupted ES run) or looked up for a shipped checkpoint, and written."""
    if timing_file(out, cell).exists():
        return json.loads(timing_file(out, cell).read_text())
    exp = cell.experiment
    run_dir = out / "runs" / cell.name
    config = cell_config(cell)
    start, cpu_start = time.perf_counter(), time.process_time()
    if exp.shipped:
        training = shipped_training(cell)
    else:
        resume = (run_dir / "run.json").exists()
        fitness = najarro_risi.penalised_fitness(config, exp.fitness_l2)
        result = train_agent(config, run_dir, executor="serial", resume=resume, fitness=fitness)
        mean_checkpoint(cell, out).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(run_dir / AGENT_FILES["mean"], mean_checkpoint(cell, out))
        training = {
            "generations": int(result.state.generation),
            "reached_at": result.reached_at,
            "final_mean_fitness": float(result.history["mean"][-1]),
        }
    timing = {
        "cell": cell.name,
        "agent": cell.agent,
        "horizon": cell.horizon,
        "run": cell.seed,
        **training,
        # a reward task has no best possible fitness, so "reached H" is not defined there
        # (nor for shipped checkpoints that predate recording it)
        "reached_h": (
            training["reached_at"] is not None
            if exp.stop_at and training["generations"] is not None
            else None
        ),
        "max_generations": exp.generations,
        "train_seconds": time.perf_counter() - start,
        "train_cpu_seconds": time.process_time() - cpu_start,
        "commit": commit,
    }
    write_atomic(timing_file(out, cell), json.dumps(timing))
    return timing


def evaluation_agent(cell: Cell, out: Path, evaluation: str) -> PlasticAgent:
    """The agent one evaluation runs: the mean θ, its frozen twin, or the best θ."""
    if evaluation == "best":
        return load_checkpoint(best_checkpoint(cell, out)).make_agent()
    return load_checkpoint(mean_checkpoint(cell, out)).make_agent(frozen=evaluation == "frozen")


def evaluate_cell(cell: Cell, out: Path, evaluation: str, commit: str) -> dict[str, Any]:
    """Run one evaluation of a cell on the protocol's seeds and write its file; returns its
    timings: ``eval_seconds`` and ``eval_cpu_seconds`` for the mean θ, with ``_frozen`` or
    ``_best`` after them (and ``commit_frozen``, ``commit_best``) for the others. The frozen
    twin is capped at ``frozen_cap``."""
    exp = cell.experiment
    suffix = "" if evaluation == "mean" else f"_{evaluation}"
    start, cpu_start = time.perf_counter(), time.process_time()
    table = evaluate(
        evaluation_agent(cell, out, evaluation),
        exp.env_id,
        cell.horizon,
        episodes=exp.episodes,
        seed=EVAL_SEED,
        max_lifetime=exp.frozen_cap if evaluation == "frozen" else exp.max_lifetime,
        name=cell.agent,
        run=cell.seed,
    )
    timing = {
        f"eval_seconds{suffix}": time.perf_counter() - start,
        f"eval_cpu_seconds{suffix}": time.process_time() - cpu_start,
        **({f"commit{suffix}": commit} if suffix else {}),
    }
    timings = {**json.loads(timing_file(out, cell).read_text()), **timing}
    write_atomic(timing_file(out, cell), json.dumps(timings))
    write_table(table, cell_file(out, cell, evaluation))  # last: it marks the evaluation done
    return timing


def run_cell(job: tuple[Cell, str, str]) -> dict[str, Any]:
    """Train one cell if it is not trained (resuming an interrupted run), then run the
    evaluations it lacks (:func:`pending`); returns its timings and the source commit it
    ran at (the job's third item: a grid resumed later may span commits)."""
    cell, out_text, commit = job
    out = Path(out_text)
    timing = train_cell(cell, out, commit)
    for evaluation in pending(cell, out):
        timing |= evaluate_cell(cell, out, evaluation, commit)
    return timing


def training_note(timing: dict[str, Any]) -> str:
    """How a cell's training went, in a few words (the progress bar, the report)."""
    if timing["generations"] is None:
        return "shipped; its training is not recorded"
    if timing["reached_h"] is None:
        return f"trained {timing['generations']} generations"
    if timing["reached_h"]:
        return f"reached H after {timing['reached_at']} generations"
    return f"did not reach H in {timing['generations']} generations"


def _quiet(line: str) -> None:
    """The default ``say``: print nothing."""


def recorded_front_end(recorded: Mapping[str, Any]) -> dict[str, Any]:
    """The front end of the SNN cells of a recorded ``experiment.json``: its ``front_end``;
    the reference's where that is None (written while None meant the reference); the one
    before the SNN screen (``snn_screen.TODAY``) where the record has none (it predates the
    field)."""
    if "front_end" not in recorded:
        return asdict(TODAY)
    return recorded["front_end"] or asdict(reference_front_end())


def recorded_settings(exp: Experiment) -> dict[str, Any]:
    """``exp`` as ``experiment.json`` records it: its fields as JSON, the SNN front end
    explicit (:attr:`Experiment.snn_front_end`)."""
    return json.loads(json.dumps(asdict(exp) | {"front_end": asdict(exp.snn_front_end)}))


def changed_settings(exp: Experiment, recorded: dict[str, Any]) -> list[str]:
    """The settings of ``exp`` that differ from a folder's recorded ``experiment.json``;
    a setting the record lacks (it predates the field) counts as its default, except the
    front end (:func:`recorded_front_end`)."""
    now = recorded_settings(exp)
    required = {f.name: getattr(exp, f.name) for f in fields(Experiment)
                if f.default is MISSING and f.default_factory is MISSING}  # fmt: skip
    defaults = json.loads(json.dumps(asdict(Experiment(**required))))
    recorded = {**recorded, "front_end": recorded_front_end(recorded)}
    return [key for key, value in now.items() if recorded.get(key, defaults[key]) != value]


def check_same_experiment(exp: Experiment, out: Path) -> None:
    """Refuse to continue a run folder whose cells were made under other settings: its
    finished cells would be read back as if this experiment had made them."""
    path = out / "experiment.json"
    if not path.is_file():
        return
    changed = changed_settings(exp, json.loads(path.read_text()))
    if changed:
        raise ValueError(
            f"{out} holds a run with other settings ({', '.join(changed)} differ from "
            f"{path}); its finished cells would be reused as if made with these. Give "
            "another --out, or run with the recorded settings to continue it"
        )


def run_experiment(
    exp: Experiment,
    out: Path,
    executor: str = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
    say: Callable[[str], None] = _quiet,
    start: float | None = None,
    command: str = "",
) -> dict[str, Any]:
    """Run every unfinished cell, then write tables and figures; returns the report dict.

    ``say(line)`` announces the phases that show no progress. ``start``: the
    ``time.perf_counter()`` the report's wall time counts from (default: now). ``command``:
    the command line recorded in ``report.json`` beside the source commit.
    """
    start = time.perf_counter() if start is None else start
    commit = source_commit()  # the code this invocation runs (a file edited later is not it)
    check_same_experiment(exp, out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "cells").mkdir(exist_ok=True)
    (out / "experiment.json").write_text(json.dumps(recorded_settings(exp), indent=2) + "\n")
    cells = exp.cells()
    todo = [c for c in cells if pending(c, out)]
    todo.sort(key=lambda c: -c.horizon)  # longest first, so no long cell runs alone at the end
    if todo:
        done = len(cells) - len(todo)
        say(
            f"running {len(todo)} of {len(cells)} cells ({executor} executor); the first run "
            f"after installing compiles the kernels first (~40 s at {done}/{len(cells)})..."
        )
    jobs = [(cell, str(out), commit) for cell in todo]
    bar = tqdm(total=len(cells), initial=len(cells) - len(todo), unit="cell", disable=not progress)
    with bar:
        for _, timing in iter_jobs(executor, run_cell, jobs, workers, address):
            bar.set_postfix_str(f"{timing['cell']} {training_note(timing)}")
            bar.update(1)
    without_best = cells_without_best(exp, out)
    if without_best:
        say(f"no best checkpoint for {len(without_best)} of {len(cells)} cells (e.g. "
            f"{best_checkpoint(without_best[0], out)}): their best θ is not evaluated")  # fmt: skip
    yardsticks = [(exp, name, h, str(out)) for name in BASELINE_AGENTS for h in exp.horizons
                  if not yardstick_file(out, name, h).exists()]  # fmt: skip
    if yardsticks:
        say(f"evaluating the random and static yardsticks ({len(yardsticks)} jobs of "
            f"{exp.yardstick_episodes} lifetimes)...")  # fmt: skip
        for _ in iter_jobs(executor, run_yardstick, yardsticks, workers, address):
            pass
    say("summarising: the lifetimes table, bootstrap confidence intervals and figures...")
    return write_outputs(exp, out, start, command, commit)


def cells_without_best(exp: Experiment, out: Path) -> list[Cell]:
    """The trained (or shipped) cells that have no best checkpoint (:func:`lacks_best`)."""
    return [cell for cell in exp.cells() if lacks_best(cell, out)]


def gather(exp: Experiment, out: Path, evaluation: str) -> pd.DataFrame:
    """The lifetimes of one evaluation of every cell (the best θ's: of those that have one);
    the mean's with the yardsticks' after them."""
    paths = [cell_file(out, cell, evaluation) for cell in exp.cells()]
    if evaluation == "best":
        paths = [path for path in paths if path.exists()]
    if evaluation == "mean":
        paths += [yardstick_file(out, y, h) for y in BASELINE_AGENTS for h in exp.horizons]
    tables = [read_table(path) for path in paths]
    return pd.concat(tables, ignore_index=True) if tables else make_table([])


def configurations(table: pd.DataFrame) -> pd.DataFrame:
    """The rows of trained agents: ``table`` without the yardsticks'."""
    return table[~table["agent"].isin(BASELINE_AGENTS)]


_FIT_COLUMNS = ("A", "A_low", "A_high", "B", "B_low", "B_high", "r2")


def no_fit_rows(regression: pd.DataFrame, table: pd.DataFrame) -> pd.DataFrame:
    """``regression`` with a row of NaN fits for each agent of ``table`` it lacks (none of its
    cells reached H), so every agent is reported, and an empty fit keeps its columns."""
    fitted = set(regression["agent"]) if "agent" in regression else set()
    missing = sorted(set(table["agent"]) - fitted)
    rows = [{"agent": a, "horizons": [], **dict.fromkeys(_FIT_COLUMNS, math.nan)} for a in missing]
    columns = ["agent", "horizons", *_FIT_COLUMNS]
    return pd.concat([regression, pd.DataFrame(rows, columns=columns)], ignore_index=True)


def write_outputs(exp: Experiment, out: Path, start: float, command: str = "",
                  commit: str | None = None) -> dict[str, Any]:  # fmt: skip
    """Gather the cells into the lifetimes tables (:data:`LIFETIMES`), ``cells.csv``,
    results tables, the controls (``plasticity.csv``/``.md``, ``best.csv``/``.md``),
    verdicts (``verdicts.csv`` and, as Markdown, ``verdicts.md``), figures and report (whose
    wall time runs from ``start``, a ``time.perf_counter()``, to the figures written; it
    records ``command`` and ``commit``, the source commit of the code that wrote them,
    default now's)."""
    table, frozen, best = (gather(exp, out, e) for e in EVALUATIONS)
    for evaluation, lifetimes in zip(EVALUATIONS, (table, frozen, best), strict=True):
        write_table(lifetimes, out / LIFETIMES[evaluation])
    timings = [json.loads(timing_file(out, c).read_text()) for c in exp.cells()]
    cells = pd.DataFrame(timings)
    cells.to_csv(out / "cells.csv", index=False)
    evaluated = [c for c in cells if c.startswith("eval_cpu_seconds")]
    report: dict[str, Any] = {
        "experiment": exp.name,
        "command": command,
        "commit": commit or source_commit(),
        "settings": asdict(exp),
        "cells": len(cells),
        "cells_reached_h": int(cells["reached_h"].eq(True).sum()),
        "cells_unjudged": int(cells["reached_h"].isna().sum()),
        "cells_without_best": [c.name for c in cells_without_best(exp, out)],
        "cpu_seconds_train": float(cells["train_cpu_seconds"].sum()),
        "cpu_seconds_eval": float(cells[evaluated].sum().sum()),
        "python": platform.python_version(),
        "extension_kinds": list(exp.extensions),
        "ci": metrics.CI_METHOD,
        "yardsticks": list(BASELINE_AGENTS),
        "frozen_cap": exp.frozen_cap,
    }
    agents = configurations(table)
    if exp.env_id.endswith("CartPole-v1"):
        kind = "lifespan"
        by_h = with_reached_counts(metrics.lifespan_by_horizon(table), cells)
        reached, _, _ = verdicts.reached_only(table, cells)
        regression = no_fit_rows(metrics.horizon_regression(reached), agents)
        excluded = cells[~cells["reached_h"].eq(True)].groupby("agent").size()
        regression["cells_excluded"] = [int(excluded.get(a, 0)) for a in regression["agent"]]
        regression.to_csv(out / "regression.csv", index=False)
        report["regression"] = regression.to_dict("records")
        roles = [in_paper_roles(exp, f) for f in (table, cells, frozen)]
        found = verdicts.judge_ann_slopes(*roles[:2], frozen=roles[2])
        found += verdicts.judge_snn_indefinite(*roles[:2], frozen=roles[2])
    else:
        kind = "reward"
        by_h = metrics.reward_by_horizon(table)
        ann = ANT_ANN.get(exp.name, "ann-abcd-ff")
        found = verdicts.judge_ant(table, cells, frozen=frozen, ann=ann,
                                   budget=najarro_risi.budget_note())  # fmt: skip
    by_h.to_csv(out / "results_by_horizon.csv", index=False)
    report["by_horizon"] = by_h.to_dict("records")
    sides = {"plastic": agents, "mean": agents, "frozen": frozen, "best": best}
    for name, (names, caption) in CONTROLS.items():
        compared = controls.comparison(sides[names[0]], sides[names[1]], names, kind == "reward")
        compared.to_csv(out / f"{name}.csv", index=False)
        write_atomic(out / f"{name}.md", f"{caption}\n\n{controls.markdown(compared, names)}")
        report[name] = compared.to_dict("records")
    verdicts.verdict_table(found).to_csv(out / "verdicts.csv", index=False)
    write_atomic(out / "verdicts.md", verdicts.markdown_document(found))
    report["verdicts"] = [v.to_dict() for v in found]
    for filename, groups in rule_panels(exp).items():
        plots.panels(table, groups, out / filename, kind)
    report["wall_seconds_this_invocation"] = time.perf_counter() - start
    write_atomic(out / "report.json", json.dumps(report, indent=2, default=str) + "\n")
    return report


def with_reached_counts(by_h: pd.DataFrame, cells: pd.DataFrame) -> pd.DataFrame:
    """``by_h`` with ``cells`` and ``cells_reached_h`` per (agent, horizon)."""
    counts = cells.groupby(["agent", "horizon"])["reached_h"].agg(
        cells="size", cells_reached_h=lambda r: int(r.eq(True).sum())
    )
    return by_h.merge(counts.reset_index(), on=["agent", "horizon"], how="left")
