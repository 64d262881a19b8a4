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


def test_extra_generations_run_exactly_that_many_after_the_rule_is_met(tmp_path):
    fitness = Sphere(num_params=5)
    rule = StopRule(target=-1.0, patience=3)
    met = run_es(fitness, HYPER, np.zeros(5), seed=0, generations=500, stop=rule).reached_at
    extended = StopRule(target=-1.0, patience=3, extra=7)
    result = run_es(fitness, HYPER, np.zeros(5), 0, 500, out=tmp_path / "run", stop=extended)
    assert result.reached_at == met and result.state.generation == met + 7
    # a budget after H may run past `generations`; a resumed run is not extended again
    short = run_es(fitness, HYPER, np.zeros(5), 0, met, stop=extended)
    assert short.state.generation == met + 7
    again = run_es(fitness, HYPER, np.zeros(5), 0, 500, out=tmp_path / "run", resume=True,
                   stop=extended)  # fmt: skip
    assert again.state.generation == met + 7


def test_a_run_that_never_meets_the_rule_stops_at_generations_despite_extra():
    rule = StopRule(target=1.0, patience=3, extra=50)  # a sphere's best fitness is 0
    result = run_es(Sphere(num_params=5), HYPER, np.zeros(5), seed=0, generations=12, stop=rule)
    assert result.reached_at is None and result.state.generation == 12


def test_rule_finished_by_hand():
    rule = StopRule(target=10.0, patience=2, extra=3)
    assert not rule.finished([10, 10, 1, 1], generations=4)  # met after 2: runs to 5
    assert rule.finished([10, 10, 1, 1, 1], generations=4)
    assert rule.finished([1, 1, 1], generations=3) and not rule.finished([1, 1], generations=3)
    with pytest.raises(ValueError, match="extra generations must be an int >= 0"):
        StopRule(1.0, extra=-1)


def test_extra_generations_is_a_training_option_that_needs_stop_at():
    config = TrainConfig(agent="ann-oja", horizon=200, stop_at=0.95, extra_generations=100)
    assert config.stop_rule(config.fitness()) == StopRule(190.0, 3, extra=100)
    with pytest.raises(ValueError, match="extra_generations counts from reaching stop_at"):
        TrainConfig(agent="ann-oja", extra_generations=5).stop_rule(config.fitness())
