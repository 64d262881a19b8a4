"""Training until the horizon is reached: the stop rule and how runs use it."""

from __future__ import annotations

import numpy as np
import pytest

from timegen.baselines.agent_training import TrainConfig
from timegen.baselines.es import ESHyperParams
from timegen.baselines.fitness import Sphere
from timegen.baselines.training import StopRule, run_es


def test_the_rule_needs_patience_consecutive_generations_at_the_target():
    rule = StopRule(target=10.0, patience=3)
    assert rule.reached_at([9, 10, 11, 9, 10, 10, 12, 3]) == 7
    assert rule.reached_at([10, 10, 9, 10, 10]) is None
    assert StopRule(5.0, patience=1).reached_at([1, 5]) == 2
    with pytest.raises(ValueError, match="patience must be an int >= 1"):
        StopRule(1.0, patience=0)


HYPER = ESHyperParams(population=16, sigma=0.1, lr=0.05, antithetic=True, optimizer="adam")


def test_a_run_stops_once_the_rule_is_met_and_says_when():
    fitness = Sphere(num_params=5)
    rule = StopRule(target=-1.0, patience=3)
    result = run_es(fitness, HYPER, np.zeros(5), seed=0, generations=500, stop=rule)
    means = result.history["mean"]
    assert result.reached_at == len(means) < 500
    assert (np.all(means[-3:] >= -1.0) and means[-4] < -1.0) or np.all(means[-4:] >= -1.0)
    unstopped = run_es(fitness, HYPER, np.zeros(5), seed=0, generations=len(means))
    np.testing.assert_array_equal(unstopped.history["mean"], means)  # the same run, cut short


def test_a_resumed_run_that_met_the_rule_runs_no_more_generations(tmp_path):
    fitness = Sphere(num_params=5)
    rule = StopRule(target=-1.0, patience=3)
    first = run_es(fitness, HYPER, np.zeros(5), 0, 500, out=tmp_path / "run", stop=rule)
    again = run_es(fitness, HYPER, np.zeros(5), 0, 900, out=tmp_path / "run", resume=True,
                   stop=rule)  # fmt: skip
    assert again.state.generation == first.state.generation == first.reached_at


def test_stop_at_is_a_fraction_of_h_and_refused_on_reward_tasks():
    config = TrainConfig(agent="ann-oja", horizon=200, stop_at=0.95, patience=2)
    assert config.stop_rule(config.fitness()) == StopRule(190.0, 2)
    assert TrainConfig(agent="ann-oja").stop_rule(config.fitness()) is None
    with pytest.raises(ValueError, match=r"stop_at must be in \(0, 1\]"):
        TrainConfig(agent="ann-oja", stop_at=1.5).stop_rule(config.fitness())
    ant = TrainConfig(agent="ann-abcd", env="timegen/Ant-v5", horizon=50, stop_at=0.9)
    with pytest.raises(ValueError, match="reward task"):
        ant.stop_rule(ant.fitness())
