"""The plasticity scale as a recorded setting: rate = scale·max(θ, 0) in the numpy reference
and both kernel families, in checkpoints (an old one loads at 10⁻³ with the results it had)
and in ``timegen train --rate-scale``."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from tests.baselines.test_kernels import check_steps_equal_reference
from tests.baselines.test_kernels_single import check_single_actions_equal_reference
from timegen.baselines import load_checkpoint, make_agent, najarro_risi, save_checkpoint
from timegen.baselines.agent_training import TrainConfig, train_agent
from timegen.baselines.es import ESHyperParams
from timegen.baselines.parameters import RATE_SCALE, to_theta, to_values
from timegen.baselines.reproduce import shipped_checkpoints
from timegen.cli import main
from timegen.evaluate import evaluate
from timegen.protocol import EVAL_SEED

REPO_CARTPOLE = shipped_checkpoints().parents[1] / "reproduction" / "cartpole"
"""The full CartPole run, whose lifetimes of the shipped checkpoints predate the setting."""


def _metadata(path) -> dict:
    """The metadata a checkpoint file holds, as written."""
    with np.load(path, allow_pickle=False) as data:
        return json.loads(str(data["metadata"]))


def test_a_rate_at_scale_1e_2_by_hand():
    # rate = 10⁻²·max(θ, 0): θ = -1 -> 0, θ = 2 -> 0.02, θ = 0.05 -> 5·10⁻⁴
    got = to_values("W1.eta", np.array([[-1.0, 2.0, 0.05]]), "snn", rate_scale=1e-2)
    np.testing.assert_allclose(got, [[0.0, 0.02, 5e-4]], rtol=1e-15)
    assert to_values("W1.eta", np.array([[2.0]]), "snn").tolist() == [[0.002]]  # default 10⁻³
    np.testing.assert_allclose(to_theta("W1.alpha", got, "ann", rate_scale=1e-2)[0, 1:],
                               [2.0, 0.05], rtol=1e-15)  # fmt: skip
    agent = make_agent("ann-oja", 4, 2, True, hidden=(3, 3), rate_scale=1e-2)
    theta = np.full((1, agent.num_params), 0.05)
    mats = agent.layout.unflatten(theta)
    assert mats["W1.alpha"][0, 0, 0] == np.float32(5e-4)  # 10⁻² · 0.05
    assert mats["W1"][0, 0, 0] == np.float32(0.05)  # weights keep their unit scale


def test_initial_rates_scale_with_the_setting():
    """θ₀ of a rate stays U(0, 0.1), so the initial rates are scale·U(0, 0.1)."""
    rng = np.random.default_rng(0)
    low, high = (make_agent("snn-stdp", 4, 2, True, rate_scale=s) for s in (1e-3, 1e-1))
    theta = low.init_params(rng)
    np.testing.assert_array_equal(theta, high.init_params(np.random.default_rng(0)))
    rates = [a.layout.unflatten(theta[None])["W2.A_plus"] for a in (low, high)]
    np.testing.assert_allclose(rates[1], 100 * rates[0], rtol=1e-6)
    assert 0 < rates[1].max() <= 0.01


@pytest.mark.parametrize("value", [0.0, -1e-3, float("nan"), float("inf")])
def test_a_bad_scale_is_refused_by_name(value):
    with pytest.raises(ValueError, match="rate_scale must be a finite number > 0"):
        make_agent("ann-oja", 4, 2, True, rate_scale=value)


KERNEL_KINDS = [("ann-oja", None), ("ann-abcd", None), ("snn-stdp", "lif"), ("snn-oja", "lif")]


@pytest.mark.parametrize(("kind", "neuron"), KERNEL_KINDS)
def test_kernels_equal_the_reference_at_scale_1e_1(kind, neuron):
    """Both kernel families act as the numpy reference with rates 100 times today's."""
    check_steps_equal_reference(kind, "ff", neuron, 100, rate_scale=0.1)  # throughput kernel
    check_single_actions_equal_reference(kind, "ff", neuron, rate_scale=0.1)  # latency kernel


def test_a_checkpoint_records_its_scale_and_keeps_it(tmp_path):
    agent = make_agent("snn-oja", 4, 2, True, rate_scale=1e-2)
    params = agent.init_params(np.random.default_rng(1))
    path = save_checkpoint(tmp_path / "a.npz", agent, params, "timegen/CartPole-v1", 400)
    assert _metadata(path)["rate_scale"] == 1e-2
    ck = load_checkpoint(path)
    assert ck.spec.rate_scale == 1e-2
    assert ck.make_agent().layout.rate_scale == 1e-2
    assert ck.make_agent(frozen=True).layout.rate_scale == 1e-2
    assert ck.make_agent().frozen().layout.rate_scale == 1e-2


SHIPPED = [
    ("ann-oja-ff-h100-s0", "ann-oja-ff", 0, False),
    ("snn-oja-ff-h100-s1", "snn-oja-ff", 1, True),
]
"""Shipped cells that fall within 1,000 steps (seconds to evaluate), their agent and run, and
whether their checkpoint records the scale (the ANN cells' predate the field; the SNN cells
were retrained with the reference front end after it)."""


@pytest.mark.parametrize(("cell", "agent", "run", "recorded"), SHIPPED)
def test_a_shipped_checkpoint_gives_its_recorded_results(cell, agent, run, recorded):
    """A checkpoint written before the scale was recorded loads at 10⁻³, as does one that
    records it, and each lives exactly the lifetimes the full CartPole run recorded for it
    (``reproduction/cartpole``)."""
    path = shipped_checkpoints() / f"{cell}.npz"
    assert ("rate_scale" in _metadata(path)) == recorded
    ck = load_checkpoint(path)
    assert ck.spec.rate_scale == RATE_SCALE
    assert "rate_scale" not in ck.spec.to_dict()  # run identities stay as they were
    table = evaluate(ck.make_agent(), "timegen/CartPole-v1", 100, episodes=5, seed=EVAL_SEED,
                     max_lifetime=10_000_000, name=agent, run=run)  # fmt: skip
    recorded_table = pd.read_csv(REPO_CARTPOLE / "lifetimes.csv")
    recorded_table = recorded_table[(recorded_table["agent"] == agent)
                                    & (recorded_table["horizon"] == 100)
                                    & (recorded_table["run"] == run)]  # fmt: skip
    for column in ("seed", "lifespan", "end", "total_return", "return_beyond_h"):
        assert table[column].tolist() == recorded_table[column].tolist(), column


def test_train_records_the_scale_in_its_run_and_checkpoints(tmp_path):
    config = TrainConfig(agent="ann-oja", horizon=20, hidden=(4, 4), generations=1,
                         rate_scale=1e-2, es=ESHyperParams(population=4))  # fmt: skip
    train_agent(config, tmp_path, executor="serial")
    assert load_checkpoint(tmp_path / "agent_mean.npz").spec.rate_scale == 1e-2
    problem = json.loads((tmp_path / "run.json").read_text())["problem"]
    assert problem["agent"]["rate_scale"] == 1e-2
    default = TrainConfig(agent="ann-oja", hidden=(4, 4))
    assert "rate_scale" not in default.problem(default.fitness())["agent"]


def test_the_rate_scale_option_reaches_the_agent(tmp_path, capsys):
    args = ["train", "--agent", "snn-stdp", "--env", "timegen/CartPole-v1", "--horizon", "20",
            "--hidden", "4,4", "--population", "4", "--generations", "1", "--executor",
            "serial", "--no-progress", "--rate-scale", "0.1", "--out", str(tmp_path)]  # fmt: skip
    assert main(args) == 0
    assert load_checkpoint(tmp_path / "agent_best.npz").make_agent().layout.rate_scale == 0.1
    bad = [*args[:-4], "--rate-scale", "0", "--out", str(tmp_path / "b")]
    with pytest.raises(SystemExit):
        main(bad)
    assert "--rate-scale: must be a finite number > 0, got '0'" in capsys.readouterr().err


def test_najarro_risis_unit_scale_rates_refuse_another_scale():
    with pytest.raises(ValueError, match="takes no rate_scale"):
        make_agent(najarro_risi.KIND, 4, 2, True, hidden=(4, 4), rate_scale=1e-2)
    assert make_agent(najarro_risi.KIND, 4, 2, True, hidden=(4, 4)).rate_scale == RATE_SCALE
