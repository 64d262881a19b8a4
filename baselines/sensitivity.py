"""How each verdict depends on what the paper leaves open: claim × setup -> verdict (issue 25).

A *setup* is one named CartPole run of :mod:`timegen.baselines.reproduce` that changes one
choice the paper leaves open (``timegen reproduce cartpole --setup NAME``); its run folder
has the usual files (``verdicts.csv``, ``cells.csv``, ``experiment.json``, ``report.json``).
The setups and the choice each one changes (:data:`SETUP_GROUPS`):

- **budget**: ``until-h`` (train until the population's mean reaches 0.95·H, one lifetime
  per candidate: timegen's own choices, the :data:`REFERENCE`), ``fixed-after-h`` (a fixed
  budget after reaching H), ``five-lifetimes`` (5 lifetimes per candidate);
- **plasticity scale**: ``scale-1e-2``, ``scale-1e-1`` (the reference's is 10⁻³);
- **rule form**: ``snn-oja-as-printed`` (the paper's SNN-Oja with rates averaged over
  several timesteps), ``stdp-soft-bound`` (weight-dependent STDP).

**Where the folders are.** Setup ``NAME`` is read from ``<root>/cartpole-NAME/``
(:func:`setup_folder`; root ``reproduction/`` by default); a folder given explicitly
(``--run NAME=DIR``, or ``--run DIR`` for a folder named ``cartpole-NAME``) replaces it, and
a name outside :data:`SETUPS` adds a setup (group ``other``). A setup is *not run* when its
folder is absent or incomplete: one of :data:`RUN_FILES` missing, or ``cells.csv`` lacking
cells of the grid its ``experiment.json`` describes (a run still going).

**Each setup's verdicts are its own**, read back from its ``verdicts.csv`` (the rows
:func:`timegen.baselines.verdicts.judge_ann_slopes` and ``judge_snn_indefinite`` wrote),
never recomputed: the per-configuration verdicts as written, the per-claim verdict by
:func:`timegen.baselines.verdicts.by_claim` over them. Only the configurations in the
setup's grid enter (a row with no cell at all, reached or excluded, is a configuration the
setup did not train: a reduced grid's ``ann-oja-rnn``, say). A setup whose grid has none of
a claim's configurations (or, for a configuration's row, lacks it) reads *not in its grid*
there: its row says so, and it is left out of that headline's setups.

**The headline rule**, fixed here before any sensitivity result existed. For each claim
(and, the same way, each configuration), over the setups whose grid has it:

0. ``V in X only: no other setup judges it``: a single setup's grid has it; there is no
   other setup to agree or disagree with, so it is not robust.
1. ``robust (V)``: every setup was run and every one reached the same conclusive verdict V
   (*reproduces* or *does not reproduce*).
2. ``agrees (V) in n of N setups; not run: ...``: every setup that was run reached V, but
   some were not run; robustness is not shown, and the headline rests on n setups.
3. ``inconclusive in every setup run: ...``: no setup reached a conclusive verdict, so none
   agrees or disagrees with another (each one's reason is named).
4. ``depends on GROUPS: V1 in ...; V2 in ...; inconclusive in X (why)`` otherwise: the setups
   are listed by verdict, and a setup whose verdict is inconclusive counts as not agreeing.
   GROUPS names the choices that changed a verdict: the groups of the setups whose verdict
   differs from the :data:`REFERENCE`'s (or is inconclusive); when the reference reached no
   conclusive verdict, or was not run, there is nothing to compare a change with, and every
   group with a setup that was run is named.

In 2-4, setups not run are listed (``not run: X``; 3 and 4 add ``rests on n of N setups``).
A claim's verdict in a setup covers the configurations that setup trained; when the setups
run judge different sets of them, the claim's headline ends with :data:`DIFFERENT_GRIDS` (a
difference there may be the grids', not the choice's: the rows per configuration compare
like with like).

Outputs (:func:`write_outputs`): ``sensitivity.md`` (headlines, one row per claim × setup
and per configuration × setup, each verdict with its CI, the budget beside it, and the
setups' folders and settings) and ``sensitivity.csv`` (the same rows, long format).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from timegen.baselines import verdicts
from timegen.baselines.reproduce import (
    CARTPOLE,
    paper_names,
    recorded_front_end,
    recorded_settings,
)
from timegen.baselines.setups import SETUP_NOTES
from timegen.baselines.verdicts import Verdict

SETUP_GROUPS: dict[str, tuple[str, ...]] = {
    group: tuple(name for name, note in SETUP_NOTES.items() if note.group == group)
    for group in dict.fromkeys(note.group for note in SETUP_NOTES.values())
}
"""The choice each setup changes, from :data:`timegen.baselines.setups.SETUP_NOTES` (the
reference ``until-h`` is filed under budget)."""

SETUPS = tuple(setup for group in SETUP_GROUPS.values() for setup in group)
"""Every setup of the sensitivity grid, in the tables' order."""

REFERENCE = "until-h"
"""timegen's own choices (until 0.95·H, scale 10⁻³, the shipped rule forms); every other
setup changes one of them."""

OTHER = "other"
"""The group of a setup given explicitly that is not in :data:`SETUP_GROUPS`."""

FOLDER_PREFIX = "cartpole-"
"""Setup ``NAME``'s run folder is ``<root>/cartpole-NAME``."""

DEFAULT_ROOT = Path("reproduction")
"""Where the committed run folders are."""

RUN_FILES = ("experiment.json", "cells.csv", "verdicts.csv", "report.json")
"""The files a finished run folder has (``report.json`` is written last)."""

CARTPOLE_CLAIMS = (1, 2)
"""The claims a CartPole setup judges (always listed, run or not)."""

NOT_RUN = "not run"
DIFFERENT_GRIDS = "the setups judge different configurations (compare them one by one below)"
NOT_IN_GRID = "not in its grid"

GRID_KEYS = ("name", "kinds", "topologies", "horizons", "seeds", "extensions")
"""Settings that say what was trained (the grid), not how: shown apart from the others."""

_INT_COLUMNS = ("number", "cells", "excluded", "lifetimes")


def group_of(setup: str) -> str:
    """The choice ``setup`` changes (:data:`SETUP_GROUPS`), or :data:`OTHER`."""
    return next((g for g, names in SETUP_GROUPS.items() if setup in names), OTHER)


def setup_folder(root: Path, setup: str) -> Path:
    """Where setup ``setup``'s run folder is under ``root``."""
    return Path(root) / f"{FOLDER_PREFIX}{setup}"


def setup_of_folder(folder: Path) -> str:
    """The setup a folder named ``cartpole-NAME`` holds; a ValueError for another name."""
    name = Path(folder).name
    if not name.startswith(FOLDER_PREFIX) or name == FOLDER_PREFIX:
        raise ValueError(f"cannot tell the setup of folder {folder}: its name is not "
                         f"{FOLDER_PREFIX}NAME; give it as NAME={folder}")  # fmt: skip
    return name[len(FOLDER_PREFIX) :]


def read_verdicts(path: Path) -> list[Verdict]:
    """The verdict rows of a run's ``verdicts.csv`` (:func:`verdicts.verdict_table`)."""
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    names = list(Verdict.__dataclass_fields__)
    missing = [n for n in names if n not in table.columns]
    if missing:
        raise ValueError(f"{path} is not a verdict table: it lacks column(s) "
                         f"{', '.join(missing)} (expected {', '.join(names)})")  # fmt: skip
    rows = table[names].to_dict("records")
    return [Verdict(**{k: int(v) if k in _INT_COLUMNS else v for k, v in r.items()}) for r in rows]


def in_grid(found: Iterable[Verdict]) -> list[Verdict]:
    """The rows of configurations the setup trained (at least one cell, reached or not)."""
    return [v for v in found if v.cells + v.excluded > 0]


def grid_size(settings: Mapping[str, object]) -> int:
    """How many cells ``experiment.json``'s grid has (kinds × topologies × horizons × seeds)."""
    sizes = [len(settings[k]) for k in ("kinds", "topologies", "horizons", "seeds")]  # type: ignore[arg-type]
    return int(np.prod(sizes))


@dataclass(frozen=True)
class SetupRun:
    """One setup's run folder, read back."""

    setup: str
    folder: Path
    problem: str = ""
    """Why the setup counts as not run (empty: the folder is complete)."""
    found: tuple[Verdict, ...] = ()
    """Its verdict rows, configurations in its grid only (:func:`in_grid`)."""
    settings: dict = field(default_factory=dict)
    """Its ``experiment.json``."""
    cells: pd.DataFrame = field(default_factory=pd.DataFrame)
    """Its ``cells.csv`` (one row per trained agent: generations run, reached H...)."""

    @property
    def ran(self) -> bool:
        """Whether the folder is complete."""
        return not self.problem

    @property
    def group(self) -> str:
        """The choice this setup changes."""
        return group_of(self.setup)


def folder_problem(folder: Path) -> str:
    """Why ``folder`` is not a finished run (empty when it is)."""
    if not folder.is_dir():
        return f"folder {folder} absent"
    missing = [name for name in RUN_FILES if not (folder / name).is_file()]
    if missing:
        return f"{folder} lacks {', '.join(missing)}"
    return ""


def load_run(setup: str, folder: Path) -> SetupRun:
    """Read setup ``setup``'s run folder; incomplete or absent, it is returned not run."""
    folder = Path(folder)
    problem = folder_problem(folder)
    if problem:
        return SetupRun(setup, folder, problem)
    settings = json.loads((folder / "experiment.json").read_text())
    cells = pd.read_csv(folder / "cells.csv")
    expected = grid_size(settings)
    if len(cells) < expected:
        return SetupRun(setup, folder, f"{folder}/cells.csv has {len(cells)} of the grid's "
                        f"{expected} cells (a run still going?)")  # fmt: skip
    found = tuple(in_grid(read_verdicts(folder / "verdicts.csv")))
    return SetupRun(setup, folder, "", found, settings, cells)


def parse_run(text: str) -> tuple[str, Path]:
    """``NAME=DIR`` or ``DIR`` (named ``cartpole-NAME``) -> (setup, folder)."""
    name, sep, folder = text.partition("=")
    if sep:
        if not name or not folder:
            raise ValueError(f"--run {text!r}: expected NAME=DIR or a folder named "
                             f"{FOLDER_PREFIX}NAME")  # fmt: skip
        return name, Path(folder)
    return setup_of_folder(Path(text)), Path(text)


def find_runs(
    root: Path = DEFAULT_ROOT, explicit: Mapping[str, Path] | None = None
) -> list[SetupRun]:
    """Every setup of :data:`SETUPS` from ``root`` (:func:`setup_folder`), then those of
    ``explicit`` (setup -> folder), which also replace a setup's folder under ``root``."""
    explicit = dict(explicit or {})
    names = list(SETUPS) + [s for s in explicit if s not in SETUPS]
    return [load_run(s, explicit.get(s, setup_folder(root, s))) for s in names]


# -- the headline -------------------------------------------------------------------------


def _conclusive(verdict: str | None) -> bool:
    return verdict in (verdicts.REPRODUCES, verdicts.FAILS)


def _listed(names: Iterable[str]) -> str:
    return ", ".join(names)


def _vague(outcomes: Mapping[str, str]) -> str:
    """The setups whose verdict is inconclusive, each with its reason: ``d (why), e (why)``."""
    return _listed(f"{s} ({verdicts.why_inconclusive(v) or 'no reason given'})"
                   for s, v in outcomes.items() if not _conclusive(v))  # fmt: skip


def by_verdict(outcomes: Mapping[str, str]) -> str:
    """The setups listed by verdict, always in this order: ``reproduces in a, b; does not
    reproduce in c; inconclusive in d (why), e (why)``."""
    parts = []
    for word in (verdicts.REPRODUCES, verdicts.FAILS):
        named = [s for s, v in outcomes.items() if v == word]
        if named:
            parts.append(f"{word} in {_listed(named)}")
    vague = _vague(outcomes)
    if vague:
        parts.append(f"{verdicts.INCONCLUSIVE} in {vague}")
    return "; ".join(parts)


def _depends_on(outcomes: Mapping[str, str], groups: Mapping[str, str]) -> list[str]:
    """The groups named by rule 4 (module docstring), in :data:`SETUP_GROUPS` order."""
    reference = outcomes.get(REFERENCE)
    if _conclusive(reference):
        changed = [s for s, v in outcomes.items() if v != reference]
    else:
        changed = list(outcomes)
    named = {groups.get(s, group_of(s)) for s in changed}
    return [g for g in [*SETUP_GROUPS, OTHER] if g in named]


def headline(outcomes: Mapping[str, str | None], groups: Mapping[str, str] | None = None) -> str:
    """The headline of one claim (or configuration) from each setup's verdict (None: not
    run), by the rule of the module docstring; ``groups`` maps setup -> group (default
    :func:`group_of`)."""
    groups = groups or {}
    if len(outcomes) == 1:
        ((setup, verdict),) = outcomes.items()
        return f"{verdict or NOT_RUN} in {setup} only: no other setup judges it"
    ran = {s: v for s, v in outcomes.items() if v is not None}
    missing = [s for s, v in outcomes.items() if v is None]
    if not ran:
        return f"{NOT_RUN} in any setup" + (f" ({_listed(missing)})" if missing else "")
    values = set(ran.values())
    if len(values) == 1 and _conclusive(next(iter(values))):
        (verdict,) = values
        if not missing:
            return f"robust ({verdict})"
        return f"agrees ({verdict}) in {len(ran)} of {len(outcomes)} setups; {NOT_RUN}: " + (
            _listed(missing)
        )
    rest = f"; {NOT_RUN}: {_listed(missing)} (rests on {len(ran)} of {len(outcomes)} setups)"
    rest = rest if missing else ""
    if not any(_conclusive(v) for v in ran.values()):
        return f"{verdicts.INCONCLUSIVE} in every setup run: {_vague(ran)}{rest}"
    return f"depends on {_listed(_depends_on(ran, groups))}: {by_verdict(ran)}{rest}"


# -- the tables ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Budget:
    """What one setup spent training the agents behind one verdict (its run's records)."""

    population: int
    lifetimes_per_candidate: int
    max_generations: int
    stop_at: float
    patience: int
    generations: tuple[float, float, float]
    """Generations each trained agent ran (``cells.csv``): min, median, max (NaN: unknown)."""

    @classmethod
    def of(cls, run: SetupRun, agents: Iterable[str], min_horizon: int = 0) -> Budget:
        """The budget of ``agents``' cells at H >= ``min_horizon`` in ``run``; a cell of a
        kind that stands for a paper kind (``stands_for``, the rule-form setups) counts as
        that kind's."""
        s = run.settings
        cells = run.cells
        agent = cells["agent"].replace(paper_names(s.get("stands_for") or (), s["topologies"]))
        mine = cells[agent.isin(list(agents)) & (cells["horizon"] >= min_horizon)]
        ran = pd.to_numeric(mine.get("generations", pd.Series(dtype=float)), errors="coerce")
        ran = ran.dropna().to_numpy(float)
        spread = (ran.min(), float(np.median(ran)), ran.max()) if len(ran) else (np.nan,) * 3
        return cls(int(s["es"]["population"]), int(s["train_episodes"]), int(s["generations"]),
                   float(s["stop_at"]), int(s["patience"]), spread)  # fmt: skip

    def describe(self) -> str:
        """In a few words, as the tables print it."""
        plan = f"{self.max_generations} generations"
        if self.stop_at:
            plan = f"≤ {plan}, until {self.stop_at:g}·H ({self.patience} in a row)"
        low, median, high = self.generations
        ran = "ran: not recorded" if np.isnan(median) else (
            f"ran {low:.0f}–{high:.0f} (median {median:.0f})"
        )  # fmt: skip
        return (f"{self.population} candidates × {self.lifetimes_per_candidate} lifetime(s); "
                f"{plan}; {ran}")  # fmt: skip

    def columns(self) -> dict[str, object]:
        """The CSV's budget columns."""
        row = {k: v for k, v in asdict(self).items() if k != "generations"}
        low, median, high = self.generations
        return row | {"generations_min": low, "generations_median": median, "generations_max": high}


BUDGET_COLUMNS = (
    "population",
    "lifetimes_per_candidate",
    "max_generations",
    "stop_at",
    "patience",
    "generations_min",
    "generations_median",
    "generations_max",
)

COLUMNS = (
    "level",
    "number",
    "claim",
    "configuration",
    "setup",
    "group",
    "status",
    "verdict",
    "estimate",
    "reason",
    "cells",
    "excluded",
    "lifetimes",
    "budget",
    *BUDGET_COLUMNS,
    "folder",
    "headline",
)
"""The columns of ``sensitivity.csv``: one row per (claim or configuration) × setup."""


def _min_horizon(number: int) -> int:
    """The horizons a claim's verdict reads start here (claim 2: H >= 400)."""
    return verdicts.INDEFINITE_FROM if number == 2 else 0


def _entry(level: str, number: int, configuration: str, run: SetupRun,
           found: Verdict | None, agents: list[str]) -> dict[str, object]:  # fmt: skip
    """One row of the table: ``found`` (None: not run, or not in the setup's grid)."""
    row: dict[str, object] = dict.fromkeys(COLUMNS, "")
    row |= {"level": level, "number": number, "claim": verdicts.CLAIMS[number],
            "configuration": configuration, "setup": run.setup, "group": run.group,
            "folder": str(run.folder)}  # fmt: skip
    if not run.ran:
        return row | {"status": NOT_RUN, "reason": run.problem}
    if found is None:
        what = configuration or f"configuration of claim {number}"
        return row | {"status": NOT_IN_GRID, "reason": f"{run.setup}'s grid has no {what}"}
    budget = Budget.of(run, agents, _min_horizon(number))
    return row | budget.columns() | {
        "configuration": ", ".join(agents) if level == "claim" else configuration,
        "status": "run", "verdict": found.verdict, "estimate": found.estimate,
        "reason": found.reason, "cells": found.cells, "excluded": found.excluded,
        "lifetimes": found.lifetimes, "budget": budget.describe(),
    }  # fmt: skip


def _with_headline(rows: list[dict[str, object]]) -> list[dict[str, object]]:
    """``rows`` (one claim's or configuration's, one per setup) with their headline."""
    judged = [r for r in rows if r["status"] != NOT_IN_GRID]
    outcomes = {str(r["setup"]): (str(r["verdict"]) if r["status"] == "run" else None)
                for r in judged}  # fmt: skip
    groups = {str(r["setup"]): str(r["group"]) for r in judged}
    text = headline(outcomes, groups) if judged else f"{NOT_IN_GRID} of any setup"
    return [r | {"headline": text} for r in rows]


def claims_of(runs: Iterable[SetupRun]) -> list[int]:
    """The claims to list: CartPole's, and any other a setup judged."""
    found = {v.number for run in runs for v in run.found}
    return sorted(set(CARTPOLE_CLAIMS) | found)


def claim_rows(runs: list[SetupRun], number: int) -> list[dict[str, object]]:
    """One row per setup for claim ``number`` (:func:`verdicts.by_claim` of its rows)."""
    rows = []
    for run in runs:
        mine = [v for v in run.found if v.number == number]
        summary = verdicts.by_claim(mine)[0] if mine else None
        rows.append(_entry("claim", number, "", run, summary, [v.agent for v in mine]))
    rows = _with_headline(rows)
    grids = {r["configuration"] for r in rows if r["status"] == "run"}
    if len(grids) > 1:
        rows = [r | {"headline": f"{r['headline']}; {DIFFERENT_GRIDS}"} for r in rows]
    return rows


def configurations_of(runs: Iterable[SetupRun], number: int) -> list[str]:
    """Claim ``number``'s configurations in any setup's grid, in the order first met."""
    return list(dict.fromkeys(v.agent for run in runs for v in run.found if v.number == number))


def configuration_rows(runs: list[SetupRun], number: int, agent: str) -> list[dict[str, object]]:
    """One row per setup for configuration ``agent`` of claim ``number``."""
    rows = []
    for run in runs:
        found = next((v for v in run.found if v.number == number and v.agent == agent), None)
        rows.append(_entry("configuration", number, agent, run, found, [agent]))
    return _with_headline(rows)


def sensitivity_table(runs: list[SetupRun]) -> pd.DataFrame:
    """Every claim × setup row, then every configuration × setup row (:data:`COLUMNS`)."""
    rows = [r for n in claims_of(runs) for r in claim_rows(runs, n)]
    rows += [r for n in claims_of(runs) for agent in configurations_of(runs, n)
             for r in configuration_rows(runs, n, agent)]  # fmt: skip
    return pd.DataFrame(rows, columns=list(COLUMNS))


# -- the setups ---------------------------------------------------------------------------


def _flat(settings: Mapping[str, object], prefix: str = "") -> dict[str, object]:
    """Nested settings as ``{"es.population": 64, ...}``."""
    flat: dict[str, object] = {}
    for key, value in settings.items():
        if isinstance(value, Mapping):
            flat |= _flat(value, f"{prefix}{key}.")
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def changed_settings(settings: Mapping[str, object]) -> str:
    """The settings of a run (``experiment.json``) that differ from the full CartPole grid's
    (:data:`timegen.baselines.reproduce.CARTPOLE`), the grid itself apart; ``-`` if none. A
    run's front end is the one its record means (``reproduce.recorded_front_end``)."""
    base = _flat(recorded_settings(CARTPOLE))
    mine = _flat({**settings, "front_end": recorded_front_end(settings)})
    changed = [f"{k} {json.dumps(v)}" for k, v in mine.items()
               if k.split(".")[0] not in GRID_KEYS and base.get(k, object()) != v]  # fmt: skip
    return "; ".join(changed) or "-"


def describe_grid(settings: Mapping[str, object]) -> str:
    """``kinds × topologies × H = ... × seeds`` of a run's grid."""

    def join(key: str) -> str:
        return ", ".join(str(v) for v in settings[key])  # type: ignore[attr-defined]

    return (f"{join('kinds')} × {join('topologies')} × H = {join('horizons')} × seeds "
            f"{join('seeds')}")  # fmt: skip


def describe_evaluation(settings: Mapping[str, object]) -> str:
    """How each trained agent was evaluated: lifetimes and caps."""
    cap = int(settings["max_lifetime"])  # type: ignore[call-overload]
    frozen = min(cap, int(settings.get("frozen_max_lifetime") or cap))  # type: ignore[call-overload]
    return f"{settings['episodes']} lifetimes to {cap:,} (frozen twins to {frozen:,})"


def setups_table(runs: list[SetupRun]) -> pd.DataFrame:
    """One row per setup: group, folder, status, grid, evaluation, changed settings."""
    rows = []
    for run in runs:
        row = {"setup": run.setup, "group": run.group, "folder": str(run.folder),
               "status": "run" if run.ran else f"{NOT_RUN} ({run.problem})"}  # fmt: skip
        if run.ran:
            row |= {"grid": describe_grid(run.settings),
                    "evaluation": describe_evaluation(run.settings),
                    "settings": changed_settings(run.settings)}  # fmt: skip
        rows.append(row)
    return pd.DataFrame(rows, columns=["setup", "group", "folder", "status", "grid",
                                       "evaluation", "settings"]).fillna("-")  # fmt: skip


__all__ = [
    "CARTPOLE_CLAIMS",
    "DEFAULT_ROOT",
    "DIFFERENT_GRIDS",
    "FOLDER_PREFIX",
    "NOT_IN_GRID",
    "NOT_RUN",
    "REFERENCE",
    "RUN_FILES",
    "SETUPS",
    "SETUP_GROUPS",
    "Budget",
    "SetupRun",
    "by_verdict",
    "changed_settings",
    "find_runs",
    "group_of",
    "headline",
    "load_run",
    "parse_run",
    "read_verdicts",
    "sensitivity_table",
    "setup_folder",
    "setups_table",
]
