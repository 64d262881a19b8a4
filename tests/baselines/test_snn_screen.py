"""The pre-registered SNN front-end screen: its design as the issue states it, the gate and
the budget rule on constructed results (passing, failing, ties), and the reduced screen
end to end, resumed after losing a cell and after an interrupted training."""

import json
import math

import numpy as np
import pytest

from timegen.baselines import load_checkpoint, snn_screen
from timegen.baselines.snn_screen import Budget, choose_budget, gate, summary
from timegen.baselines.training import RECIPE
from timegen.cli import main

CAP = 1_000_000


def test_the_design_is_the_issues():
    fes = snn_screen.FRONT_ENDS
    assert len(fes) == 81 == len(set(fes))
    assert {f.substeps for f in fes} == {4, 8, 16}
    assert {f.tau_m for f in fes} == {2.0, 4.0, 8.0}
    assert {f.encoding for f in fes} == {"rate", "direct", "population"}
    assert {f.input_gain for f in fes if f.encoding == "population"} == {2.0, 4.0, 8.0}
    assert {f.input_gain for f in fes if f.encoding == "rate"} == {5.0, 20.0, 80.0}
    np.testing.assert_allclose(
        sorted({f.input_gain for f in fes if f.encoding == "direct"}), [5 / 3, 20 / 3, 80 / 3]
    )
    assert snn_screen.TODAY in fes and snn_screen.DIRECT_CENTRE in fes
    grid = snn_screen.grid_screen(snn_screen.PROBE_BUDGET)
    assert (grid.horizons, grid.seeds, grid.max_lifetime) == ((400, 800), (0, 1, 2), CAP)
    assert len(grid.cells()) == 81 * 2 * 3
    config = grid.cells()[0].config()
    budget = (config.agent, config.generations, config.episodes, config.stop_at)
    assert budget == ("snn-static", 300, 3, 0.0)
    assert config.es == RECIPE and config.neuron == "lif"
    budgets = snn_screen.BUDGET_SCREEN
    assert all(b.generations >= 300 and b.episodes >= 3 for b in budgets.budgets)
    assert budgets.horizons == (800,) and budgets.front_ends == (
        snn_screen.TODAY,
        snn_screen.DIRECT_CENTRE,
    )


def test_a_cell_trains_its_front_end():
    cell = snn_screen.grid_screen(Budget(300, 3)).cells()[-1]
    snn = cell.config().fitness().agent.snn
    fe = cell.front_end
    assert (snn.encoding, snn.substeps, snn.tau_m, snn.input_gain) == (
        fe.encoding, fe.substeps, fe.tau_m, fe.input_gain
    )  # fmt: skip
    assert cell.name == f"{fe.name}-g300x3-h800-s2"


def _records(front_end, substeps, lifespans_by_h, budget="g300x3", cap=CAP):
    """Constructed cell results: ``{H: [lifespans of seed 0, seed 1, ...]}``."""
    return [
        {"front_end": front_end, "encoding": "rate", "substeps": substeps, "tau_m": 4.0,
         "input_gain": 20.0, "budget": budget, "horizon": h, "seed": s, "lifespans": lives,
         "cap": cap}
        for h, per_seed in lifespans_by_h.items()
        for s, lives in enumerate(per_seed)
    ]  # fmt: skip


def _gate(records):
    return gate(summary(records, 800, 400), 800)


def test_the_gate_passes_when_the_best_median_at_800_reaches_the_cap():
    # a: seed medians 1e6, 1e6, 50 -> S_800 = 1e6 (passes); b: S_800 = 2e5
    a = _records("a", 4, {800: [[CAP] * 5, [CAP, CAP, CAP, 10, 10], [50] * 5], 400: [[9] * 5]})
    b = _records("b", 4, {800: [[200_000] * 5] * 3, 400: [[CAP] * 5] * 3})
    assert _gate(a + b) == {"passed": True, "front_end": "a", "statistic": CAP, "cap": CAP}


def test_the_gate_fails_and_says_what_the_best_reached():
    # a: seed medians 1e6, 60, 50 -> S_800 = 60; b: 999,999 in every lifetime
    a = _records("a", 4, {800: [[CAP] * 5, [60] * 5, [50] * 5]})
    b = _records("b", 8, {800: [[CAP - 1] * 5] * 3})
    verdict = _gate(a + b)
    assert verdict == {"passed": False, "front_end": "b", "statistic": CAP - 1, "cap": CAP}
    text = snn_screen.table_markdown(summary(a + b, 800, 400), verdict, 800, 400, "t")
    assert "**Gate: failed.**" in text and "`b`, reached 999,999" in text


def test_ties_at_800_are_broken_by_400_then_the_share_at_the_cap_then_substeps():
    full = [[CAP] * 5] * 3
    a = _records("a", 4, {800: full, 400: [[100] * 5] * 3})
    b = _records("b", 16, {800: full, 400: [[300] * 5] * 3})
    assert _gate(a + b)["front_end"] == "b"  # S_400 breaks the tie
    two_of_three = [[CAP] * 5, [CAP] * 5, [10] * 5]  # same S_800, fewer lifetimes at the cap
    c = _records("c", 4, {800: two_of_three, 400: [[300] * 5] * 3})
    assert _gate(b + c)["front_end"] == "b"
    d = _records("d", 8, {800: full, 400: [[300] * 5] * 3})
    assert _gate(b + d)["front_end"] == "d"  # all else equal: fewer sub-steps
    rows = summary(a + b + c + d, 800, 400)
    assert [r["front_end"] for r in rows] == ["d", "b", "c", "a"]
    assert [r["rank"] for r in rows] == [1, 2, 3, 4]


def test_the_gate_needs_results():
    with pytest.raises(ValueError, match="at least one front end"):
        gate([], 800)


def test_the_budget_rule_takes_the_cheapest_within_half_of_the_best():
    budgets = (Budget(300, 3), Budget(600, 3), Budget(300, 5))

    def at(budget, s800):
        return _records("x", 4, {800: [[s800] * 5] * 3}, budget=budget.name)

    base = at(budgets[0], 400) + at(budgets[1], 1000) + at(budgets[2], 700)
    assert choose_budget(base, budgets, 800) == budgets[2]  # 700 >= 1000/2, cheaper than 600x3
    close = at(budgets[0], 500) + at(budgets[1], 1000) + at(budgets[2], 400)
    assert choose_budget(close, budgets, 800) == budgets[0]  # exactly half: the cheapest
    far = at(budgets[0], 10) + at(budgets[1], 1000) + at(budgets[2], 20)
    assert choose_budget(far, budgets, 800) == budgets[1]
    with pytest.raises(ValueError, match="no results"):
        choose_budget([], budgets, 800)


def test_the_table_lists_every_front_end_with_its_statistics():
    records = _records("a", 4, {800: [[CAP] * 5] * 3, 400: [[7, 8, 9, 10, 11]] * 3})
    rows = summary(records, 800, 400)
    csv = snn_screen.table_csv(rows, 800, 400).splitlines()
    assert csv[0].endswith("S_800,S_400,reached_800,cap")
    assert csv[1].startswith("1,a,rate,4,4,20,g300x3,6,") and ",1e+06,9,1,1000000" in csv[1]
    assert math.isnan(summary(_records("b", 4, {800: [[1] * 5]}), 800, 400)[0]["S_400"])


def _reduced(tmp_path, capsys, *extra):
    out = tmp_path / "screen"
    argv = ["reproduce", "snn-screen", "--reduced", "--out", str(out), "--executor", "serial"]
    assert main([*argv, *extra]) == 0
    return out, capsys.readouterr().out


def test_the_reduced_screen_runs_end_to_end_and_resumes(tmp_path, capsys, monkeypatch):
    out, printed = _reduced(tmp_path, capsys)
    result = json.loads((out / "gate.json").read_text())
    verdict = result["gate"]
    assert verdict["front_end"] in {f.name for f in snn_screen.REDUCED_BUDGET.front_ends}
    assert f"gate {'passed' if verdict['passed'] else 'failed'}" in printed
    rows = (out / "table.csv").read_text().splitlines()
    assert len(rows) == 1 + 2  # header, two front ends at the chosen budget
    assert "**Gate:" in (out / "table.md").read_text()
    assert len((out / "budget.csv").read_text().splitlines()) == 1 + 2 * 2
    cells = sorted(p.name for p in (out / "cells").glob("*.json"))
    assert len(cells) == 2 * 2 + 2  # budget step (2 x 2 budgets at H=40) + grid's H=20 cells
    # a rerun runs nothing; a lost result is run again, with the same numbers
    lost = out / "cells" / cells[0]
    before = json.loads(lost.read_text())
    lost.unlink()
    ran = []
    real = snn_screen.run_cell
    monkeypatch.setattr(snn_screen, "run_cell", lambda job: ran.append(job[0].name) or real(job))
    _reduced(tmp_path, capsys)
    assert ran == [before["cell"]]
    assert json.loads(lost.read_text())["lifespans"] == before["lifespans"]


def test_an_interrupted_training_resumes_to_the_uninterrupted_result(tmp_path):
    """A cell whose ES run stopped after 1 of its 2 generations (as a kill would leave it)
    continues it: the same mean θ and lifespans as a cell trained in one go."""
    screen = snn_screen.grid_screen(Budget(2, 1), snn_screen.REDUCED_GRID)
    cell = screen.cells()[0]
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    once = snn_screen.run_cell((cell, str(whole), "c"))
    snn_screen.train_agent(
        snn_screen.replace(cell.config(), generations=1), cut / "runs" / cell.name, "serial"
    )
    resumed = snn_screen.run_cell((cell, str(cut), "c"))
    assert resumed["lifespans"] == once["lifespans"]
    ckpt = f"runs/{cell.name}/agent_mean.npz"
    a, b = load_checkpoint(whole / ckpt), load_checkpoint(cut / ckpt)
    np.testing.assert_array_equal(a.params, b.params)
    assert b.extra["es_generation"] == 2


def test_the_finished_screen_ships_its_chosen_front_end_and_evaluate_reproduces_it(
    tmp_path, capsys
):
    out, _ = _reduced(tmp_path, capsys)
    checkpoints = tmp_path / "checkpoints"
    argv = ["reproduce", "snn-screen", "--reduced", "--out", str(out)]
    assert main([*argv, "--ship", str(checkpoints)]) == 0
    assert "shipped 2 checkpoints" in capsys.readouterr().out
    gate = json.loads((out / "gate.json").read_text())
    chosen = gate["gate"]["front_end"]
    manifest = json.loads((checkpoints / "MANIFEST.json").read_text())
    assert manifest["experiments"]["snn-screen"]["gate"] == gate["gate"]
    shipped = sorted(manifest["files"])
    # the grid's horizons (20, 40) x its one seed, all of the chosen front end
    assert shipped == [f"snn-screen-{chosen}-{gate['budget']}-h{h}-s0.npz" for h in (20, 40)]
    for name in shipped:
        entry = manifest["files"][name]
        assert entry["front_end"] == chosen and entry["kind"] == "snn-static"
        record = json.loads((out / "cells" / f"{name[len('snn-screen-') : -4]}.json").read_text())
        assert entry["lifespans"] == record["lifespans"]
        # timegen evaluate on the shipped file, with the screen's protocol, gives them again
        args = ["--episodes", "2", "--max-lifetime", "300"]
        assert main(["evaluate", str(checkpoints / name), *args]) == 0
        rows = [line.split() for line in capsys.readouterr().out.splitlines()]
        episodes = [row for row in rows if row and row[0].isdigit()]  # episode seed lifespan
        assert [int(row[2].replace(",", "")) for row in episodes] == record["lifespans"]
        assert load_checkpoint(checkpoints / name).spec.to_dict()["settings"]["encoding"] == (
            snn_screen.front_end_named(chosen, snn_screen.REDUCED_GRID.front_ends).encoding
        )


def test_an_unfinished_screen_is_not_shipped(tmp_path, capsys):
    out = tmp_path / "screen"
    (out / "cells").mkdir(parents=True)
    code = main(["reproduce", "snn-screen", "--out", str(out), "--ship", str(tmp_path / "c")])
    assert code == 2
    assert "has no gate.json" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_ship_is_the_screens_option_only(capsys):
    assert main(["reproduce", "cartpole", "--quick", "--ship"]) == 2
    assert "--ship copies the finished SNN screen" in capsys.readouterr().err


def test_a_front_end_is_found_by_its_name_or_named_in_the_error():
    assert snn_screen.front_end_named("direct-n4-tau4-g6.667") == snn_screen.DIRECT_CENTRE
    with pytest.raises(ValueError, match="rate-n4-tau2-g5"):
        snn_screen.front_end_named("rate-n5-tau4-g20")
