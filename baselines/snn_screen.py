"""The pre-registered SNN front-end screen (issue 25, part 1), written before any result.

Why: claim 2 (plastic SNNs balance indefinitely for H >= 400) can only be tested with an
SNN that balances at all. The paper specifies no SNN front end (encoding, sub-steps, τ_m,
input gain); today's (two-neuron rate coding, 4 sub-steps, LIF τ_m = 4, input gain 20) is
timegen's choice, and its frozen agents reach 10⁶ steps in 10-20 % of lifetimes. The front
end is therefore chosen by this screen, by the *static* SNN's balance alone, never by a
plastic outcome. ("Today's" below is the front end before the screen, :data:`TODAY`; since
the gate passed, the reference SNN is the front end it chose, :func:`reference_front_end`.)

Design (fixed here before any cell was run)
-------------------------------------------
- Agent: ``snn-static``, ff, 32-32 hidden, LIF neurons, on ``timegen/CartPole-v1``.
- Front ends (:data:`FRONT_ENDS`, 81): sub-steps N ∈ {4, 8, 16} × τ_m ∈ {2, 4, 8} × input
  gain (3 values per encoding) × encoding ∈ {``rate``, ``direct``, ``population``}
  (:data:`~timegen.baselines.neurons.ENCODINGS`; their equations are in
  :mod:`timegen.baselines.neurons`).

  - τ_m ∈ {2, 4, 8} sub-steps: today's 4, halved and doubled. A membrane then remembers
    τ_m / N env steps, from 2/16 = 1/8 to 8/4 = 2: from a leaky integrator that forgets
    within an env step to one that carries its input over two.
  - ``rate`` gains {5, 20, 80}: an input neuron at rest reaches threshold (V∞ = R_m·I)
    where the scaled observation |o_k|/obs_scale_k exceeds 1/gain: 20 %, 5 % (today) and
    1.25 % of each component's useful range.
  - ``direct`` gains {5, 20, 80}·√4/6 = {5/3, 20/3, 80/3}: the same three sensitivities
    for the first hidden layer, whose weights from layer 0 are ``(6/√n_pre)·θ`` with
    n_pre = 4 (:data:`~timegen.baselines.parameters.SNN_WEIGHT_SCALE`): a hidden neuron
    fed by one unit-θ weight reaches threshold at the same |o_k|/obs_scale_k as a rate
    input neuron of the matching gain.
  - ``population`` gains {2, 4, 8}: G is a tuned neuron's current at its preferred value,
    so at rest it reaches threshold where its tuning curve exceeds 1/G, over 50 %, 75 %
    and 87.5 % of its half-width (the rate code's gains would saturate it: with τ_m = 4,
    from G ≈ 4.5 on a tuned neuron fires at every sub-step near its centre, a binary
    code).
- Seeds 0, 1, 2; training horizons H = 400 and 800; every trained agent (the ES mean θ) is
  evaluated for :data:`EVAL_EPISODES` = 5 lifetimes on the protocol's seeds
  (:data:`timegen.protocol.EVAL_SEED`), uncapped up to 10⁶ steps (a lifetime that reaches
  10⁶ is censored there and counts as 10⁶).
- Budget (:data:`PROBE_BUDGET`, at least the probe's): 300 ES generations, 3 lifetimes per
  candidate (fitness = their mean), no early stop, otherwise ``timegen train``'s defaults
  (:data:`~timegen.baselines.training.RECIPE`: population 64, σ 0.1, lr 0.02, antithetic,
  centred ranks, Adam).

Step 1, the budget screen (:data:`BUDGET_SCREEN`): today's front end and the ``direct``
front end at the grid's centre (N 4, τ_m 4, gain 20/3) at H = 800, seeds 0-2, under the
budgets (300 generations, 3 lifetimes), (600, 3) and (300, 5). A budget's score is the
better of the two front ends' statistic S (below). The screen uses the cheapest budget
(generations × lifetimes) whose score is at least half the best budget's score
(:func:`choose_budget`; ties: the cheaper). Its cells at that budget are grid cells too.

Step 2, the grid (:func:`grid_screen`): every front end at the chosen budget.

The statistic and the gate (:func:`gate`)
----------------------------------------
- A trained agent's lifespan: the median of its 5 evaluation lifetimes.
- A front end's statistic S_H: the median over its 3 seeds' agent lifespans at H.
- "Lives longest": the highest S_800; ties broken by the highest S_400, then by the larger
  share of H = 800 lifetimes that reached 10⁶, then by fewer sub-steps (cheaper), then by
  the front end's name (so that the choice is always one front end).
- The gate: that front end **passes** when S_800 >= 10⁶ (its median lifespan at H = 800
  reaches 10⁶ steps). If none does, the gate fails, and the table says what the best
  reached. The front end that passes becomes the reference SNN's.

Cost (measured 2026-12-21 with ``benchmarks/snn_screen_cost.py`` on this project's 2-core
machine while both cores ran other training: ``nice -n 10``, ``NUMBA_NUM_THREADS=1``, CPU
time, ±30 % between runs). One generation's fitness at H = 800, population 64, 3 lifetimes
per candidate, every candidate a hand-wired balancer that lives to H (the worst case). CPU
per agent-step, N = 4 / 8 / 16 sub-steps: ``rate`` 1.2 / 2.3 / 4.9 µs, ``direct`` 1.3 /
2.9 / 5.4 µs, ``population`` 1.9 / 3.6 / 6.9 µs. One generation (153,600 agent-steps) then
costs 0.17-0.30 s (N = 4), 0.35-0.55 s (N = 8), 0.75-1.05 s (N = 16); one H = 800 cell's
training (300 generations) at most 0.9-5.3 CPU-minutes, its evaluation (5 × 10⁶ steps) at
most 6-34 s. The whole screen, worst case (every lifetime to H in every generation, every
evaluation lifetime to 10⁶): training 27 cells per (encoding, N) × 300 generations × 192
lifetimes × (800 + 400) steps ≈ 15.7 core-hours, evaluation ≈ 2.3, the budget screen's
extra cells ≈ 0.4: **about 18 core-hours** at the probe's budget (:data:`CORE_HOURS_WORST_CASE`;
about 9 hours on 2 free cores), about 34 if the budget screen picks 600 generations, 29 if
it picks 5 lifetimes. Early generations live 10-100 steps, so the real cost is lower. The
ES update itself (1,300-2,000 parameters × 64 candidates) is not measured separately.

Runner: :func:`run_screen` (``timegen reproduce snn-screen --out DIR``) trains and
evaluates every cell not yet done, writing each finished cell's result atomically
(``cells/<cell>.json``, the last file a cell writes; a rerun skips it, and an interrupted
training resumes its ES run folder ``runs/<cell>/``, so a ``kill -9`` loses at most the
generation in flight), then writes ``budget.csv``/``.md`` and ``table.csv``/``.md``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from timegen.baselines.agent_training import AGENT_FILES, TrainConfig, train_agent
from timegen.baselines.checkpoint import load_checkpoint
from timegen.baselines.es import ESHyperParams
from timegen.baselines.neurons import SNNSettings
from timegen.baselines.snn_screen_report import table_csv, table_markdown
from timegen.baselines.training import RECIPE
from timegen.evaluate import evaluate
from timegen.files import write_atomic
from timegen.jobs import iter_jobs
from timegen.lifetimes import write_table
from timegen.protocol import EVAL_SEED
from timegen.provenance import source_commit

AGENT = "snn-static"
ENV_ID = "timegen/CartPole-v1"
EVAL_EPISODES = 5
"""Uncapped evaluation lifetimes per trained agent."""
CAP = 1_000_000
"""Each evaluation lifetime's cap (10⁶ steps): the gate's target."""
GATE_HORIZON, TIE_HORIZON = 800, 400
"""The gate reads S at H = 800; its first tie-break, S at H = 400."""
CORE_HOURS_WORST_CASE = 18.4
"""The full screen's worst-case cost at the probe's budget (module docstring, "Cost")."""


@dataclass(frozen=True)
class FrontEnd:
    """One SNN front end: the :class:`~timegen.baselines.neurons.SNNSettings` it sets."""

    encoding: str
    substeps: int
    tau_m: float
    input_gain: float

    @property
    def name(self) -> str:
        """E.g. ``rate-n4-tau4-g20``."""
        return f"{self.encoding}-n{self.substeps}-tau{self.tau_m:g}-g{self.input_gain:.4g}"


REFERENCE = "reference"
"""The name that ``timegen reproduce --front-end`` gives the reference front end."""


def reference_front_end() -> FrontEnd:
    """The reference SNN's front end: :class:`~timegen.baselines.neurons.SNNSettings`'
    defaults, which are the front end this screen's gate chose (a test holds them to
    ``reproduction/snn-screen/gate.json``)."""
    s = SNNSettings()
    return FrontEnd(s.encoding, s.substeps, s.tau_m, s.input_gain)


@dataclass(frozen=True)
class Budget:
    """A training budget: ES generations (no early stop) and lifetimes per candidate."""

    generations: int
    episodes: int

    @property
    def name(self) -> str:
        """E.g. ``g300x3``."""
        return f"g{self.generations}x{self.episodes}"

    @property
    def cost(self) -> int:
        """Lifetimes per candidate summed over the generations (what the budget rule ranks)."""
        return self.generations * self.episodes


RATE_GAINS = (5.0, 20.0, 80.0)
"""``rate`` input gains: threshold at 20 %, 5 %, 1.25 % of each component's range."""
DIRECT_GAINS = tuple(g * math.sqrt(4) / 6.0 for g in RATE_GAINS)
"""``direct`` input gains {5/3, 20/3, 80/3}: the same sensitivities (module docstring)."""
SUBSTEPS = (4, 8, 16)
TAUS = (2.0, 4.0, 8.0)
POPULATION_GAINS = (2.0, 4.0, 8.0)
"""``population`` input gains: a tuned neuron fires over 50 %, 75 %, 87.5 % of its
half-width."""
FRONT_ENDS = tuple(
    FrontEnd(encoding, n, tau, gain)
    for encoding, gains in (
        ("rate", RATE_GAINS),
        ("direct", DIRECT_GAINS),
        ("population", POPULATION_GAINS),
    )
    for n in SUBSTEPS
    for tau in TAUS
    for gain in gains
)
"""The grid's 81 front ends."""
TODAY = FrontEnd("rate", 4, 4.0, 20.0)
"""The front end before the screen (the SNNs of ``reproduction/cartpole`` until it passed)."""
DIRECT_CENTRE = FrontEnd("direct", 4, 4.0, DIRECT_GAINS[1])
"""The direct front end at the grid's centre."""
PROBE_BUDGET = Budget(300, 3)
BUDGETS = (PROBE_BUDGET, Budget(600, 3), Budget(300, 5))
"""The budget screen's budgets."""


@dataclass(frozen=True)
class Screen:
    """One screen step: front ends × budgets × horizons × seeds, and its evaluation."""

    name: str
    front_ends: tuple[FrontEnd, ...]
    budgets: tuple[Budget, ...]
    horizons: tuple[int, ...] = (TIE_HORIZON, GATE_HORIZON)
    seeds: tuple[int, ...] = (0, 1, 2)
    episodes: int = EVAL_EPISODES
    max_lifetime: int = CAP
    gate_horizon: int = GATE_HORIZON
    tie_horizon: int = TIE_HORIZON
    es: ESHyperParams = RECIPE
    hidden: tuple[int, ...] = (32, 32)

    def cells(self) -> list[Cell]:
        """Every (front end, budget, horizon, seed)."""
        return [
            Cell(self, fe, budget, h, seed)
            for fe in self.front_ends
            for budget in self.budgets
            for h in self.horizons
            for seed in self.seeds
        ]


BUDGET_SCREEN = Screen("budget", (TODAY, DIRECT_CENTRE), BUDGETS, horizons=(GATE_HORIZON,))
"""Step 1: the budget screen."""


def grid_screen(budget: Budget, base: Screen | None = None) -> Screen:
    """Step 2: every front end of ``base`` (default: :data:`FRONT_ENDS`) at ``budget``."""
    base = base or Screen("grid", FRONT_ENDS, (budget,))
    return replace(base, name="grid", budgets=(budget,))


REDUCED_ES = replace(RECIPE, population=4)
REDUCED_BUDGET = Screen(
    "budget",
    (FrontEnd("rate", 2, 4.0, 20.0), FrontEnd("direct", 2, 4.0, DIRECT_GAINS[1])),
    (Budget(1, 1), Budget(2, 1)),
    horizons=(40,),
    seeds=(0,),
    episodes=2,
    max_lifetime=300,
    gate_horizon=40,
    tie_horizon=20,
    es=REDUCED_ES,
    hidden=(4, 4),
)
"""The reduced budget screen (tests): 2 front ends, tiny budgets, small H, a low cap."""
REDUCED_GRID = replace(REDUCED_BUDGET, name="grid", horizons=(20, 40))
"""The reduced grid (its budget is set by :func:`choose_budget`)."""


@dataclass(frozen=True)
class Cell:
    """One training run (``snn-static`` with a front end, at a budget, H and seed) and its
    uncapped evaluation."""

    screen: Screen
    front_end: FrontEnd
    budget: Budget
    horizon: int
    seed: int

    @property
    def name(self) -> str:
        """E.g. ``rate-n4-tau4-g20-g300x3-h800-s0`` (the same in both steps)."""
        return f"{self.front_end.name}-{self.budget.name}-h{self.horizon}-s{self.seed}"

    def config(self) -> TrainConfig:
        """The training run: the front end's settings, the budget, no early stop."""
        fe = self.front_end
        return TrainConfig(
            agent=AGENT,
            env=ENV_ID,
            horizon=self.horizon,
            encoding=fe.encoding,
            substeps=fe.substeps,
            tau_m=fe.tau_m,
            input_gain=fe.input_gain,
            hidden=self.screen.hidden,
            generations=self.budget.generations,
            seed=self.seed,
            episodes=self.budget.episodes,
            stop_at=0.0,
            es=self.screen.es,
        )


def result_file(out: Path, cell: Cell) -> Path:
    """A finished cell's result (the last file it writes: it marks the cell done)."""
    return out / "cells" / f"{cell.name}.json"


def run_cell(job: tuple[Cell, str, str]) -> dict[str, Any]:
    """Train one cell (resuming its ES run) and evaluate it uncapped; write its result
    atomically and return it. A cell with a result is read back, not run."""
    cell, out_text, commit = job
    out = Path(out_text)
    if result_file(out, cell).exists():
        return json.loads(result_file(out, cell).read_text())
    run_dir = out / "runs" / cell.name
    result_file(out, cell).parent.mkdir(parents=True, exist_ok=True)
    start, cpu = time.perf_counter(), time.process_time()
    result = train_agent(cell.config(), run_dir, executor="serial",
                         resume=(run_dir / "run.json").exists())  # fmt: skip
    train_seconds, train_cpu = time.perf_counter() - start, time.process_time() - cpu
    agent = load_checkpoint(run_dir / AGENT_FILES["mean"]).make_agent()
    table = evaluate(agent, ENV_ID, cell.horizon, episodes=cell.screen.episodes,
                     seed=EVAL_SEED, max_lifetime=cell.screen.max_lifetime,
                     name=cell.front_end.name, run=cell.seed)  # fmt: skip
    write_table(table, out / "cells" / f"{cell.name}.csv")
    record = {
        "cell": cell.name,
        **asdict(cell.front_end),
        "front_end": cell.front_end.name,
        "budget": cell.budget.name,
        "generations": cell.budget.generations,
        "train_episodes": cell.budget.episodes,
        "horizon": cell.horizon,
        "seed": cell.seed,
        "lifespans": [int(x) for x in table["lifespan"]],
        "cap": cell.screen.max_lifetime,
        "final_mean_fitness": float(result.history["mean"][-1]),
        "train_seconds": train_seconds,
        "train_cpu_seconds": train_cpu,
        "eval_seconds": time.perf_counter() - start - train_seconds,
        "commit": commit,
    }
    write_atomic(result_file(out, cell), json.dumps(record))
    return record


Progress = Callable[[dict[str, Any]], None]
"""Called with each cell's result as it finishes."""


def run_cells(screen: Screen, out: Path, executor: str = "process", workers: int | None = None,
              address: str | None = None,
              progress: Progress | None = None) -> list[dict]:  # fmt: skip
    """Run every cell of ``screen`` without a result; returns all its cells' results."""
    commit = source_commit()
    (out / "cells").mkdir(parents=True, exist_ok=True)
    cells = screen.cells()
    todo = [c for c in cells if not result_file(out, c).exists()]
    todo.sort(key=lambda c: -c.horizon * c.budget.cost * c.front_end.substeps)  # long first
    jobs = [(cell, str(out), commit) for cell in todo]
    for _, record in iter_jobs(executor, run_cell, jobs, workers, address):
        if progress:
            progress(record)
    return [json.loads(result_file(out, c).read_text()) for c in cells]


# -- the statistic, the budget rule and the gate (pure functions of the results) ---------


def agent_lifespan(record: dict[str, Any]) -> float:
    """A trained agent's lifespan: the median of its evaluation lifetimes."""
    return float(np.median(record["lifespans"]))


def statistic(records: Sequence[dict[str, Any]], horizon: int) -> float:
    """S_H: the median over seeds of the agents' lifespans at ``horizon`` (nan: none)."""
    values = [agent_lifespan(r) for r in records if r["horizon"] == horizon]
    return float(np.median(values)) if values else math.nan


def reached_share(records: Sequence[dict[str, Any]], horizon: int) -> float:
    """Share of the evaluation lifetimes at ``horizon`` that reached their cap."""
    lives = [x >= r["cap"] for r in records if r["horizon"] == horizon for x in r["lifespans"]]
    return float(np.mean(lives)) if lives else math.nan


def _nan_low(x: float) -> float:
    return -math.inf if math.isnan(x) else x


def summary(records: Sequence[dict[str, Any]], gate_horizon: int, tie_horizon: int) -> list[dict]:
    """One row per (front end, budget), ranked by the gate's order (best first)."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in records:
        groups.setdefault((r["front_end"], r["budget"]), []).append(r)
    rows = []
    for (name, budget), rs in groups.items():
        first = rs[0]
        rows.append({
            "front_end": name, "encoding": first["encoding"], "substeps": first["substeps"],
            "tau_m": first["tau_m"], "input_gain": first["input_gain"], "budget": budget,
            "agents": len(rs), f"S_{gate_horizon}": statistic(rs, gate_horizon),
            f"S_{tie_horizon}": statistic(rs, tie_horizon),
            f"reached_{gate_horizon}": reached_share(rs, gate_horizon), "cap": first["cap"],
        })  # fmt: skip
    rows.sort(key=lambda row: rank_key(row, gate_horizon, tie_horizon))
    for i, row in enumerate(rows, 1):
        row["rank"] = i
    return rows


def rank_key(row: dict[str, Any], gate_horizon: int, tie_horizon: int) -> tuple:
    """The gate's order, best first: S at the gate's H, S at the tie H, share of gate-H
    lifetimes at the cap (each higher first), fewer sub-steps, then the name."""
    return (
        -_nan_low(row[f"S_{gate_horizon}"]),
        -_nan_low(row[f"S_{tie_horizon}"]),
        -_nan_low(row[f"reached_{gate_horizon}"]),
        row["substeps"],
        row["front_end"],
    )


def gate(rows: Sequence[dict[str, Any]], gate_horizon: int) -> dict[str, Any]:
    """The gate on :func:`summary` rows: the first (longest-living) front end passes when
    its S at ``gate_horizon`` reaches the cap. ``{"passed", "front_end", "statistic",
    "cap"}``."""
    if not rows:
        raise ValueError("the gate needs at least one front end's results")
    best = rows[0]
    value = best[f"S_{gate_horizon}"]
    return {"passed": bool(value >= best["cap"]), "front_end": best["front_end"],
            "statistic": value, "cap": best["cap"]}  # fmt: skip


def choose_budget(records: Sequence[dict[str, Any]], budgets: Sequence[Budget],
                  gate_horizon: int) -> Budget:  # fmt: skip
    """The budget screen's rule: a budget's score is the best front end's S at the gate's
    H; the cheapest budget scoring at least half the best score (ties: the cheaper)."""
    score = {}
    for b in budgets:
        by_front_end: dict[str, list[dict]] = {}
        for r in records:
            if r["budget"] == b.name:
                by_front_end.setdefault(r["front_end"], []).append(r)
        values = [_nan_low(statistic(rs, gate_horizon)) for rs in by_front_end.values()]
        score[b.name] = max(values, default=-math.inf)
    best = max(score.values())
    if best == -math.inf:
        raise ValueError("the budget screen has no results at the gate's horizon")
    ok = [b for b in budgets if score[b.name] >= best / 2]
    return min(ok, key=lambda b: (b.cost, b.generations))


# -- outputs ------------------------------------------------------------------------------


def write_tables(out: Path, stem: str, screen: Screen, records: Sequence[dict[str, Any]],
                 title: str, with_gate: bool) -> dict[str, Any] | None:  # fmt: skip
    """Write ``<stem>.csv`` and ``<stem>.md`` of ``records``; returns the gate's result when
    ``with_gate`` (else None)."""
    g, t = screen.gate_horizon, screen.tie_horizon
    rows = summary(records, g, t)
    verdict = gate(rows, g) if with_gate else None
    write_atomic(out / f"{stem}.csv", table_csv(rows, g, t))
    write_atomic(out / f"{stem}.md", table_markdown(rows, verdict, g, t, title))
    return verdict


def front_end_named(name: str, front_ends: Sequence[FrontEnd] = FRONT_ENDS) -> FrontEnd:
    """The screen's front end called ``name`` (e.g. ``direct-n4-tau4-g6.667``); an error
    naming a few valid names otherwise."""
    for fe in front_ends:
        if fe.name == name:
            return fe
    some = ", ".join(fe.name for fe in front_ends[:: max(1, len(front_ends) // 4)])
    raise ValueError(f"no SNN front end of the screen is called {name!r}; names are "
                     f"ENCODING-nSUBSTEPS-tauTAU-gGAIN, e.g. {some}")  # fmt: skip


def chosen_cells(out: Path) -> tuple[dict[str, Any], list[Cell]]:
    """The finished screen in ``out``: its ``gate.json`` and every step-2 cell of the front
    end its gate chose (each horizon and seed); an error while the screen is unfinished."""
    path = out / "gate.json"
    if not path.is_file():
        raise FileNotFoundError(
            f"{out} has no gate.json: the SNN screen has not finished there; run "
            f"'timegen reproduce snn-screen --out {out}' (it resumes) first"
        )
    result = json.loads(path.read_text())
    step1 = REDUCED_BUDGET if result.get("reduced") else BUDGET_SCREEN
    budget = next(b for b in step1.budgets if b.name == result["budget"])
    step2 = grid_screen(budget, REDUCED_GRID if result.get("reduced") else None)
    chosen = front_end_named(result["gate"]["front_end"], step2.front_ends)
    return result, [cell for cell in step2.cells() if cell.front_end == chosen]


def chosen_front_end(out: Path) -> FrontEnd:
    """The front end the finished screen in ``out`` chose (:func:`chosen_cells`)."""
    return chosen_cells(out)[1][0].front_end


def run_screen(out: Path, reduced: bool = False, executor: str = "process",
               workers: int | None = None, address: str | None = None,
               progress: Progress | None = None) -> dict[str, Any]:  # fmt: skip
    """Step 1 (the budget screen), the budget rule, step 2 (the grid), the tables; returns
    ``{"budget": name, "gate": gate(...)}`` (also ``gate.json``). Resumable: finished cells
    are read back."""
    step1 = REDUCED_BUDGET if reduced else BUDGET_SCREEN
    out.mkdir(parents=True, exist_ok=True)
    records = run_cells(step1, out, executor, workers, address, progress)
    budget = choose_budget(records, step1.budgets, step1.gate_horizon)
    title = f"SNN front-end screen, step 1: the budget (chosen: {budget.name})"
    write_tables(out, "budget", step1, records, title, with_gate=False)
    step2 = grid_screen(budget, REDUCED_GRID if reduced else None)
    records = run_cells(step2, out, executor, workers, address, progress)
    title = f"SNN front-end screen, step 2: the grid at {budget.name}"
    verdict = write_tables(out, "table", step2, records, title, with_gate=True)
    result = {"budget": budget.name, "reduced": reduced, "gate": verdict}
    write_atomic(out / "gate.json", json.dumps(result, indent=2) + "\n")
    return result
