"""The learning table: does each reference kind learn CartPole at horizon H?

For every kind × topology × seed, OpenAI-ES (the default recipe of ``timegen train``,
:data:`timegen.baselines.training.RECIPE`: population 64, σ 0.1, lr 0.02, mirrored sampling,
centred ranks, Adam) runs until the generation mean fitness first reaches ``target`` (a
fraction of H) or ``generations`` have run; the cell records that first generation
(0-based, as in ``log.csv``), or none.

    python benchmarks/learning_table.py --horizon 200 --out runs/learning-h200
    python benchmarks/learning_table.py --horizon 800 --generations 300 --target 0.95 \\
        --kinds ann-oja ann-abcd snn-stdp snn-oja --topologies ff --out runs/learning-h800

Each finished cell is appended to ``OUT/cells.csv`` at once (a rerun skips finished cells);
``OUT/table.md`` is the table. ``--before DIR`` adds the cells of another run (e.g. the same
command on an older checkout) as a "before" column. The ES loop is the trainer's own
(:func:`timegen.baselines.learning.first_generation`), evaluated in this process (numba uses
every core).
"""

from __future__ import annotations

import argparse
import csv
import os
from pathlib import Path

from timegen.baselines import AGENTS
from timegen.baselines.agent_training import TrainConfig
from timegen.baselines.learning import first_generation

COLUMNS = ("kind", "topology", "seed", "horizon", "target", "first", "generations", "last_mean",
           "best_mean", "diverged", "seconds")  # fmt: skip


def run_cell(kind: str, topology: str, seed: int, horizon: int, target: float,
             generations: int) -> dict:  # fmt: skip
    """Train one cell until the generation mean reaches ``target``; its table row."""
    config = TrainConfig(agent=kind, horizon=horizon, topology=topology, seed=seed,
                         generations=generations)  # fmt: skip
    r = first_generation(config, target)
    return {
        "kind": kind, "topology": topology, "seed": seed, "horizon": horizon,
        "target": target, "first": "" if r.first is None else r.first,
        "generations": len(r.means), "last_mean": round(r.means[-1], 2),
        "best_mean": round(max(r.means), 2), "diverged": r.diverged,
        "seconds": round(r.seconds, 2),
    }  # fmt: skip


def read_cells(path: Path) -> dict[tuple[str, str, int], dict]:
    """Finished cells of ``path`` (``cells.csv``), keyed by (kind, topology, seed)."""
    if not path.is_file():
        return {}
    with path.open() as f:
        return {(r["kind"], r["topology"], int(r["seed"])): r for r in csv.DictReader(f)}


def append_cell(path: Path, row: dict) -> None:
    """Append one finished cell (header first if the file is new), flushed to disk."""
    new = not path.is_file()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, COLUMNS, lineterminator="\n")
        if new:
            writer.writeheader()
        writer.writerow(row)
        f.flush()
        os.fsync(f.fileno())


def cell_text(row: dict | None, limit: int) -> str:
    """``first generation`` or ``not within N`` (best mean) for one cell."""
    if row is None:
        return "—"
    if row["first"] != "":
        return str(row["first"])
    return f"not within {limit} (best {float(row['best_mean']):.0f})"


def table(cells: dict, before: dict, kinds, topologies, seeds, limit: int) -> str:
    """The Markdown table: one row per kind and topology, one column per seed (and before)."""
    head = ["kind", "topology", *(f"seed {s}" for s in seeds)]
    if before:
        head += [f"before, seed {s}" for s in seeds]
    head.append("reached")
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for kind in kinds:
        for topo in topologies:
            now = [cells.get((kind, topo, s)) for s in seeds]
            row = [kind, topo, *(cell_text(r, limit) for r in now)]
            if before:
                row += [cell_text(before.get((kind, topo, s)), limit) for s in seeds]
            done = sum(r is not None and r["first"] != "" for r in now)
            row.append(f"{done}/{len(seeds)}")
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--horizon", type=int, default=200)
    p.add_argument("--target", type=float, default=0.975, help="fraction of H (0.975·200 = 195)")
    p.add_argument("--generations", type=int, default=100)
    p.add_argument("--kinds", nargs="+", default=list(AGENTS), choices=list(AGENTS))
    p.add_argument("--topologies", nargs="+", default=["ff", "rnn"], choices=["ff", "rnn"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--before", type=Path, help="a run directory of the same command to compare")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "cells.csv"
    target = args.target * args.horizon
    for kind in args.kinds:
        for topo in args.topologies:
            for seed in args.seeds:
                if (kind, topo, seed) in read_cells(path):
                    continue
                row = run_cell(kind, topo, seed, args.horizon, target, args.generations)
                append_cell(path, row)
                first = "-" if row["first"] == "" else row["first"]
                print(
                    f"{kind:11s} {topo:3s} seed {seed}: first={first:>4} "
                    f"best={row['best_mean']:8.1f} {row['seconds']:7.1f}s",
                    flush=True,
                )
    before = read_cells(args.before / "cells.csv") if args.before else {}
    text = table(read_cells(path), before, args.kinds, args.topologies, args.seeds,
                 args.generations)  # fmt: skip
    (args.out / "table.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
