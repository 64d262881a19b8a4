"""Two versions of the kernels in one process, alternating: the A/B for kernel changes.

Each version of ``baselines/kernels`` (a git revision, or ``work`` for the working tree) is
copied into its own package under a temporary folder and imported beside the other, so
that both run on the same core in the same minutes; every round runs each version once,
on one thread, timed in CPU seconds, and each version's best round is kept. On this
project's shared 2-core VM a single measurement can drop to about half speed for seconds
at a time; rounds alternated within one process see the same spells, and the best of
several rounds is steady to a few per cent where separate processes differed by up to 2x.

    python benchmarks/kernel_ab.py 112b207 work lat:snn-static:1:20000 blk:ann-oja:64:2000

A case is ``KERNEL:KIND:POPULATION:HORIZON[:HIDDEN]``: ``lat`` (latency,
``cartpole_lifetimes_single``) or ``blk`` (throughput, ``cartpole_lifetimes``), a ff
agent kind, the number of hand-wired balancers (every plasticity update computed,
changing nothing), their horizon, and hidden sizes such as ``8x8`` (default ``32x32``).
Prints each version's agent-steps per CPU second, B/A, and whether both gave the same
lifespans.
"""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the tests' fixtures
from tests.controllers import balancing_params  # noqa: E402
from timegen.baselines import make_agent  # noqa: E402

PACKAGE = "timegen.baselines.kernels"
KERNELS = {"lat": "cartpole_lifetimes_single", "blk": "cartpole_lifetimes"}


def kernel_sources(rev: str) -> dict[str, str]:
    """The kernel package's modules at git revision ``rev`` (``work``: the working tree)."""
    folder = ROOT / "baselines" / "kernels"
    if rev == "work":
        return {p.name: p.read_text() for p in folder.glob("*.py")}
    listed = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "--name-only", rev,
                             "baselines/kernels/"], capture_output=True, text=True,
                            check=True).stdout.split()  # fmt: skip
    return {
        Path(f).name: subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{f}"],
                                     capture_output=True, text=True, check=True).stdout
        for f in listed if f.endswith(".py")
    }  # fmt: skip


def load_version(rev: str, name: str, into: Path):
    """Version ``rev`` of the kernels as package ``name`` (its own imports renamed)."""
    package = into / name
    package.mkdir()
    for file, source in kernel_sources(rev).items():
        (package / file).write_text(source.replace(PACKAGE, name))
    importlib.invalidate_caches()
    return importlib.import_module(name)


def compare(versions: dict, case: str, rounds: int) -> str:
    """One case's line: each version's best rate, B/A, same lifespans."""
    kernel, kind, pop, horizon, *hidden = case.split(":")
    sizes = tuple(int(h) for h in hidden[0].split("x")) if hidden else (32, 32)
    agent = make_agent(kind, 4, 2, True, "ff", hidden=sizes)
    params = np.tile(balancing_params(agent), (int(pop), 1))
    seeds = list(range(int(pop)))
    runs = {rev: getattr(module, KERNELS[kernel]) for rev, module in versions.items()}
    lifespans = {}
    for rev, run in runs.items():
        run(agent, params[:1], horizon=10)  # compile
        lifespans[rev] = run(agent, params, horizon=int(horizon), seeds=seeds).lifespan
    best = dict.fromkeys(runs, np.inf)
    for _ in range(rounds):
        for rev, run in runs.items():
            start = time.process_time()
            run(agent, params, horizon=int(horizon), seeds=seeds)
            best[rev] = min(best[rev], time.process_time() - start)
    rates = {rev: lifespans[rev].sum() / best[rev] / 1e6 for rev in runs}
    a, b = list(runs)
    same = np.array_equal(lifespans[a], lifespans[b])
    shown = "  ".join(f"{rev}={rate:.3f}M" for rev, rate in rates.items())
    return f"{case:32s} {shown}  B/A={rates[b] / rates[a]:.3f}  same lifespans: {same}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", help="version A: a git revision, or 'work'")
    parser.add_argument("b", help="version B: a git revision, or 'work'")
    parser.add_argument("cases", nargs="+", help="KERNEL:KIND:POPULATION:HORIZON[:HIDDEN]")
    parser.add_argument("--rounds", type=int, default=7, help="alternated rounds (default 7)")
    args = parser.parse_args()
    numba.set_num_threads(1)
    with tempfile.TemporaryDirectory() as folder:
        sys.path.insert(0, folder)
        versions = {rev: load_version(rev, f"kernels_{i}", Path(folder))
                    for i, rev in enumerate((args.a, args.b))}  # fmt: skip
        for case in args.cases:
            print(compare(versions, case, args.rounds), flush=True)


if __name__ == "__main__":
    main()
