"""``timegen train-rl``: Stable-Baselines3 training at a horizon, ONNX export and the check
that ONNX and SB3 act alike. Skipped (saying why) without the extra ``timegen[sb3]``."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from timegen.cli import main
from timegen.submission import load_submission

MISSING = [m for m in ("stable_baselines3", "sb3_contrib", "torch")
           if importlib.util.find_spec(m) is None]  # fmt: skip
pytestmark = pytest.mark.skipif(
    bool(MISSING),
    reason=f"the SB3 training path needs the extra timegen[sb3] ({', '.join(MISSING)} not "
    'installed): pip install -e ".[sb3]"',
)


def test_hyperparameters_are_the_zoos_on_cartpole_and_sb3s_elsewhere():
    from timegen.sb3 import CARTPOLE_ZOO, hyperparameters

    assert hyperparameters("ppo", "timegen/CartPole-v1") == {"n_envs": 8, **CARTPOLE_ZOO}
    assert hyperparameters("ppo", "timegen/CartPole-LongPole-v1")["n_steps"] == 32  # base task
    assert hyperparameters("ppo", "timegen/Hopper-v5") == {"n_envs": 8}
    assert hyperparameters("sac", "timegen/InvertedPendulum-v5") == {"n_envs": 1}


@pytest.mark.slow  # 6-20 s each (torch's import, a training, an export): run with -m slow
@pytest.mark.parametrize(
    ("algo", "env", "state"),
    [
        ("ppo", "timegen/CartPole-v1", {}),
        ("recurrent-ppo", "timegen/CartPole-v1", {"h_in": "h_out", "c_in": "c_out"}),
        ("sac", "timegen/InvertedPendulum-v5", {}),
    ],
)
def test_train_rl_exports_an_onnx_policy_that_acts_as_sb3_does(tmp_path, algo, env, state):
    """A tiny budget: the command trains at H, writes ONNX + model + record, and its check
    compared SB3's and the ONNX policy's actions on the sample observations."""
    args = ["train-rl", "--algo", algo, "--env", env, "--horizon", "100", "--seed", "3",
            "--timesteps", "256", "--out", str(tmp_path), "--no-progress"]  # fmt: skip
    assert main(args) == 0
    stem = f"{algo}-h100-s3"
    assert (tmp_path / f"{stem}.onnx").is_file() and (tmp_path / f"{stem}.zip").is_file()
    record = json.loads((tmp_path / f"{stem}.json").read_text())
    assert record["config"]["horizon"] == 100 and record["state"] == state
    assert record["check"]["compared"] > 0
    submission = load_submission(tmp_path / f"sb3-{algo}-{env.split('/')[-1]}.toml")
    assert submission.is_onnx and [p.name for p in submission.checkpoints[100]] == [f"{stem}.onnx"]
    assert main(args) == 0  # resumable: the second call skips the finished run


def test_training_envs_are_truncated_at_the_horizon(tmp_path):
    from timegen.sb3 import RLConfig, make_envs

    envs = make_envs(RLConfig("ppo", "timegen/CartPole-v1", horizon=7, out=str(tmp_path)), 2)
    envs.reset()
    for _ in range(6):
        _, _, dones, _ = envs.step(np.ones(2, dtype=np.int64) * np.array([0, 1]))
        assert not dones.any()
    _, _, dones, infos = envs.step(np.array([0, 1]))
    assert dones.all() and all(info["TimeLimit.truncated"] for info in infos)


def test_training_counts_the_episodes_that_reached_h(tmp_path):
    """At H = 7 an untrained CartPole policy lives ~20 steps, so (nearly) every training
    episode is truncated at H; at H = 10⁶ none can be in 256 steps: H never shaped it."""
    from timegen.sb3 import RLConfig, TrainingEpisodes, train

    counts = {}
    for horizon in (7, 10**6):
        counts[horizon] = TrainingEpisodes()
        config = RLConfig("ppo", "timegen/CartPole-v1", horizon=horizon, timesteps=256,
                          out=str(tmp_path))  # fmt: skip
        train(config, progress=False, episodes=counts[horizon])
    short, long = counts[7], counts[10**6]
    assert short.ended >= 256 // 7 - 8 and short.truncated >= 0.8 * short.ended
    assert long.ended > 0 and long.truncated == 0


def test_a_mismatching_export_fails_loudly(tmp_path):
    """An ONNX file that is not the model's policy (here: a constant action, the one SB3
    takes least often) is refused by the check, naming the step and both actions."""
    from tests.onnx_models import constant_logits
    from timegen.sb3 import ExportMismatch, RLConfig, check_export, sample_observations, train

    config = RLConfig("ppo", "timegen/CartPole-v1", horizon=50, timesteps=256, out=str(tmp_path))
    model = train(config, progress=False)
    obs, alive = sample_observations(config, model, lifetimes=4, steps=50)
    expected = model.predict(obs[alive], deterministic=True)[0]
    wrong = constant_logits(tmp_path / "wrong.onnx", int(expected.mean() < 0.5))
    with pytest.raises(ExportMismatch, match=r"at step \d+, lifetime \d+, SB3 acts"):
        check_export(model, wrong, {}, obs, alive)


@pytest.mark.slow  # two recurrent trainings, 30-70 s: run with -m slow
def test_a_recurrent_export_is_checked_with_sb3s_state_and_a_wrong_one_fails(tmp_path):
    """Recurrent PPO: the check feeds SB3's own (h, c) to the ONNX policy each step, so its
    own export passes with no action differing; another model's export fails at the first
    step it acts otherwise. The free-running disagreements are counted, not refused."""
    from timegen import sb3
    from timegen.sb3 import RECURRENT_STATE, ExportMismatch, RLConfig, check_export

    def trained(seed: int):
        config = RLConfig("recurrent-ppo", "timegen/CartPole-v1", horizon=50, seed=seed,
                          timesteps=256, out=str(tmp_path))  # fmt: skip
        return config, sb3.train(config, progress=False)

    config, model = trained(0)
    _, other = trained(1)
    obs, alive = sb3.sample_observations(config, model, lifetimes=4, steps=50)
    own = tmp_path / "own.onnx"
    assert sb3.export_onnx(model, own) == RECURRENT_STATE
    check = check_export(model, own, RECURRENT_STATE, obs, alive)
    assert check["compared"] == int(alive.sum()) and check["ties"] == 0
    assert 0 <= check["free_running_disagreements"] <= check["compared"]
    foreign = tmp_path / "foreign.onnx"
    sb3.export_onnx(other, foreign)
    with pytest.raises(ExportMismatch, match=r"at step \d+, lifetime \d+, SB3 acts"):
        check_export(model, foreign, RECURRENT_STATE, obs, alive)
