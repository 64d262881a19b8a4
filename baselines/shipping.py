"""Shipping a finished reproduction run: its checkpoints into the package, its agents onto
the leaderboard, each with how it was trained and whether it reached H."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from timegen.baselines import snn_screen
from timegen.baselines.agent_training import AGENT_FILES
from timegen.baselines.reproduce import Cell, Experiment, best_checkpoint
from timegen.confine import SHIPPED, shipped_folders
from timegen.files import write_atomic
from timegen.tasks import TASKS

SUITE_AGENTS: dict[str, str] = {"cartpole": "ann-abcd-ff", "ant": "snn-abcd-ff"}
"""The reference agent each experiment also enters in every perturbation-suite task of its
base task (the task table's ``base_id``): one agent per base task keeps the board's build
to minutes (each suite entry scores every checkpoint of its agent again)."""


def suite_tasks(base_id: str) -> list[tuple[str, str]]:
    """``(perturbation name, suite id)`` of each suite task of ``base_id``, in the task
    table's order; the name is the id's middle part (``HeavyPole`` of
    ``timegen/CartPole-HeavyPole-v1``)."""
    stem, version = base_id.rsplit("-", 1)
    return [(task.id[len(stem) + 1 : -len(version) - 1], task.id)
            for task in TASKS.values() if task.base_id == base_id]  # fmt: skip


def describe_training(exp: Experiment, cells: list[dict[str, Any]], command: str) -> str:
    """How a reference entry's agents were trained and whether they reached H (one line for
    its submission's ``description``)."""
    es = exp.es
    mirrored = ", mirrored sampling" if es.antithetic else ""
    recipe = (f"OpenAI-ES, population {es.population}, σ {es.sigma}, {es.optimizer} lr "
              f"{es.lr}{mirrored}, {es.shaping} fitness")  # fmt: skip
    if exp.stop_at:
        until = (f"until the population's mean fitness reached {exp.stop_at:g}·H for "
                 f"{exp.patience} generations (at most {exp.generations})")  # fmt: skip
        reached = sum(bool(c.get("reached_h")) for c in cells)
        outcome = f"; {reached} of {len(cells)} agents reached H"
    else:
        until, outcome = f"for {exp.generations} generations", ""
    seeds = f"seed{'s' * (len(exp.seeds) > 1)} {', '.join(map(str, exp.seeds))}"
    return f"Trained with {recipe}, {until}, {seeds}, by `{command}`{outcome}."


def ship(exp: Experiment, out: Path, checkpoints: Path, submissions: Path,
         command: str) -> list[Path]:  # fmt: skip
    """Copy a finished full run's checkpoints into the package and enter them as submissions.

    Writes ``checkpoints/<prefix><cell>.npz`` (the mean θ, prefix ``ant-`` for the Ant) and
    ``checkpoints/<prefix><cell>-best.npz`` (the best θ, the ES run's ``agent_best.npz``;
    a run without one for every cell is refused before anything is copied), records in
    ``checkpoints/MANIFEST.json`` the command, the experiment settings and every file's
    cell with how its training went (generations, ``reached_at``, ``reached_h``), which θ
    it holds (``theta``: ``mean`` or ``best``) and its counterpart (``best`` / ``mean``:
    the other file's name), and writes
    one ``submissions/<prefix><agent>.toml`` per (kind, topology) listing its checkpoints per
    training horizon, its description saying how it was trained and whether it reached H;
    beside each its frozen twin ``<prefix><agent>-frozen.toml`` (:func:`frozen_twin`); plus
    the perturbation-suite entries of :data:`SUITE_AGENTS` (without twins).
    """
    prefix = "" if exp.name == "cartpole" else f"{exp.name}-"
    check_best_checkpoints(exp, out)
    exp_settings = json.loads((out / "experiment.json").read_text())
    checkpoints.mkdir(parents=True, exist_ok=True)
    submissions.mkdir(parents=True, exist_ok=True)
    manifest_path = checkpoints / "MANIFEST.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {"files": {}}
    manifest.setdefault("experiments", {})[exp.name] = {"command": command,
                                                        "experiment": exp_settings}  # fmt: skip
    training: dict[str, dict[str, Any]] = {}
    for cell in exp.cells():
        name, best = f"{prefix}{cell.name}.npz", f"{prefix}{cell.name}-best.npz"
        shutil.copyfile(out / "checkpoints" / f"{cell.name}.npz", checkpoints / name)
        shutil.copyfile(best_checkpoint(cell, out), checkpoints / best)
        timing = json.loads((out / "cells" / f"{cell.name}.json").read_text())
        training[cell.name] = timing
        entry = manifest_entry(exp, cell, timing)
        manifest["files"][name] = {**entry, "theta": "mean", "best": best}
        manifest["files"][best] = {**entry, "theta": "best", "mean": name}
    manifest.pop("command", None)  # the first format kept one command for every file
    manifest.pop("experiment", None)
    write_atomic(manifest_path, json.dumps(manifest, indent=2, default=str) + "\n")
    written = []
    suite_agent = SUITE_AGENTS.get(exp.name)
    for kind in exp.kinds:
        for topology in exp.topologies:
            agent = f"{kind}-{topology}"
            mine = [training[c.name] for c in exp.cells() if c.agent == agent]
            description = describe_training(exp, mine, command)
            if kind in exp.extensions:
                description = f"Extension: the paper does not run {kind}. {description}"
            files = {
                horizon: [
                    checkpoint_name(checkpoints, submissions, kind,
                                    f"{prefix}{agent}-h{horizon}-s{seed}.npz")
                    for seed in exp.seeds
                ]
                for horizon in exp.horizons
            }  # fmt: skip
            name = f"{prefix}{agent}"
            twin, twin_description = frozen_twin(name, description)
            entries = [(name, exp.env_id, description, False),
                       (twin, exp.env_id, twin_description, True)]  # fmt: skip
            if agent == suite_agent:
                entries += [
                    (f"{name}-{p.lower()}", suite_id,
                     f"Perturbation suite ({p} at 2H), trained on the unperturbed task. "
                     f"{description}", False)
                    for p, suite_id in suite_tasks(exp.env_id)
                ]  # fmt: skip
            for entry, env_id, text, frozen in entries:
                path = submissions / f"{entry}.toml"
                toml = submission_toml(entry, env_id, text, kind, topology, files, frozen)
                write_atomic(path, toml)
                written.append(path)
    return written


SCREEN_PREFIX = "snn-screen-"
"""File prefix of the SNN screen's shipped checkpoints (``snn-screen-<cell>.npz``)."""


def ship_screen(out: Path, checkpoints: Path, command: str) -> list[Path]:
    """Ship the finished SNN screen's evidence: the ES mean θ of every step-2 cell of the
    front end its gate chose (each horizon and seed), as ``checkpoints/snn-screen-<cell>.npz``.

    ``MANIFEST.json`` lists each file with its front end, budget, horizon, seed and the
    evaluation lifespans the gate read (``timegen evaluate`` on the file with the screen's
    protocol gives them again), and the gate itself under ``experiments["snn-screen"]``.
    Refused while the screen is unfinished (no ``gate.json``). Returns the files written.
    """
    result, cells = snn_screen.chosen_cells(out)
    missing = [c.name for c in cells if not (out / "runs" / c.name / AGENT_FILES["mean"]).is_file()]
    if missing:
        raise FileNotFoundError(f"{out}/runs/{missing[0]}/ has no {AGENT_FILES['mean']}: "
                                "ship the screen folder its cells were trained in")  # fmt: skip
    checkpoints.mkdir(parents=True, exist_ok=True)
    manifest_path = checkpoints / "MANIFEST.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {"files": {}}
    screen = cells[0].screen
    manifest.setdefault("experiments", {})["snn-screen"] = {
        "command": command, **result,
        "evaluation": {"episodes": screen.episodes, "max_lifetime": screen.max_lifetime},
    }  # fmt: skip
    written = []
    for cell in cells:
        record = json.loads(snn_screen.result_file(out, cell).read_text())
        name = f"{SCREEN_PREFIX}{cell.name}.npz"
        shutil.copyfile(out / "runs" / cell.name / AGENT_FILES["mean"], checkpoints / name)
        manifest["files"][name] = {
            "experiment": "snn-screen", "kind": snn_screen.AGENT, "topology": "ff",
            "horizon": cell.horizon, "seed": cell.seed, "front_end": cell.front_end.name,
            "budget": cell.budget.name, "final_mean_fitness": record["final_mean_fitness"],
            "lifespans": record["lifespans"], "cap": record["cap"], "theta": "mean",
        }  # fmt: skip
        written.append(checkpoints / name)
    write_atomic(manifest_path, json.dumps(manifest, indent=2, default=str) + "\n")
    return written


def checkpoint_name(checkpoints: Path, submissions: Path, kind: str, file: str) -> str:
    """How a submission in ``submissions`` lists ``checkpoints/file``: ``shipped:file`` when
    ``checkpoints`` is a folder agent ``kind`` ships (found wherever the board folder lies,
    :func:`timegen.confine.resolve_shipped`), else its path relative to ``submissions``."""
    if checkpoints.resolve() in shipped_folders(kind):
        return f"{SHIPPED}{file}"
    return Path(os.path.relpath(checkpoints / file, submissions)).as_posix()


def check_best_checkpoints(exp: Experiment, out: Path) -> None:
    """Refuse a run whose cells do not all have a best checkpoint (naming the first)."""
    missing = [best_checkpoint(cell, out) for cell in exp.cells()
               if not best_checkpoint(cell, out).is_file()]  # fmt: skip
    if missing:
        raise FileNotFoundError(
            f"{len(missing)} of {len(exp.cells())} cells of {out} have no best checkpoint "
            f"(e.g. {missing[0]}); ship a run whose ES run folders (runs/<cell>/) still hold "
            "agent_best.npz beside agent_mean.npz"
        )


def manifest_entry(exp: Experiment, cell: Cell, timing: dict[str, Any]) -> dict[str, Any]:
    """A shipped file's cell and how its training went (its ``MANIFEST.json`` entry)."""
    training = ("generations", "reached_at", "reached_h", "final_mean_fitness")
    return {
        "experiment": exp.name, "kind": cell.kind, "topology": cell.topology,
        "horizon": cell.horizon, "seed": cell.seed, **{k: timing.get(k) for k in training},
    }  # fmt: skip


def frozen_twin(name: str, description: str) -> tuple[str, str]:
    """The name and description of reference entry ``name``'s frozen twin (its submission
    says ``frozen = true``): ``<name>-frozen``, the same checkpoints with plasticity off."""
    return (
        f"{name}-frozen",
        f"Frozen twin of {name}: the same checkpoints with every plasticity rate set to 0 "
        f"(everything else kept), to show what plasticity buys or costs. {description}",
    )


def submission_toml(name: str, env_id: str, description: str, kind: str, topology: str,
                    files: Mapping[Any, Sequence[str]], frozen: bool = False) -> str:  # fmt: skip
    """A reference entry's submission file: its agent kind (scored as its frozen twin when
    ``frozen``) and checkpoints per horizon."""
    lines = [
        f'name = "{name}"',
        'authors = ["timegen reference agents"]',
        f'env_id = "{env_id}"',
        f"description = {json.dumps(description, ensure_ascii=False)}",
        "",
        "[agent]",
        f'kind = "{kind}"',
        f'topology = "{topology}"',
        *(["frozen = true"] if frozen else []),
        "",
        "[checkpoints]",
    ]
    for horizon, paths in files.items():
        lines.append(f'"{horizon}" = [{", ".join(json.dumps(p) for p in paths)}]')
    return "\n".join(lines) + "\n"


__all__ = [
    "SCREEN_PREFIX",
    "SUITE_AGENTS",
    "check_best_checkpoints",
    "checkpoint_name",
    "describe_training",
    "frozen_twin",
    "manifest_entry",
    "ship",
    "ship_screen",
    "submission_toml",
    "suite_tasks",
]
