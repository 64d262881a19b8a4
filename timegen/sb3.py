"""Stable-Baselines3 agents trained at a training horizon, exported to ONNX for scoring.

The extra ``timegen[sb3]`` (stable-baselines3, sb3-contrib, torch) is needed; nothing else in
timegen imports this module. :func:`train` trains one agent on ``gym.make(env_id,
horizon=H)`` (timegen's :class:`~timegen.wrappers.TrainingHorizon`: every episode is
truncated at step H, never terminated there, as everywhere in timegen), seeded, with a
progress bar; :func:`export_onnx` writes its deterministic policy with the conventions of
:mod:`timegen.onnx_policy`; :func:`check_export` runs both on sample observations and fails
loudly when their actions differ. ``timegen train-rl`` does all three.

**Algorithms** (:data:`ALGOS`) and what their ONNX holds:

- ``ppo`` (``MlpPolicy``): Discrete, the logits ``[batch, n]`` (SB3's deterministic action is
  their argmax); Box, the Gaussian mean ``[batch, act_dim]`` (clipped to the space, as SB3's
  ``predict`` clips it).
- ``recurrent-ppo`` (sb3-contrib's ``MlpLstmPolicy``): the same outputs, plus the actor
  LSTM's hidden and cell state as state tensors ``h_in -> h_out``, ``c_in -> c_out``, each
  ``[batch, lstm_layers, hidden]`` (batch first; SB3 keeps them ``[layers, batch,
  hidden]``). SB3 zeroes them at an episode start, as timegen zeroes them at a lifetime's.
- ``sac`` (Box only): the squashed mean ``tanh(μ)`` mapped onto the box, SB3's
  deterministic, unscaled action.

**Hyperparameters** (:func:`hyperparameters`): on CartPole those of the RL Baselines3 Zoo
for ``CartPole-v1`` (``ppo.yml``), for PPO and recurrent PPO alike, the latter with an LSTM
of :data:`LSTM_HIDDEN` units (sb3-contrib's default is 256); elsewhere SB3's defaults.
Chosen by that rule before any result, never tuned here.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from timegen import __version__
from timegen.onnx_policy import OnnxPolicy, action_spec, observation_size
from timegen.tasks import get_task

ALGOS = ("ppo", "recurrent-ppo", "sac")
"""The algorithms ``timegen train-rl`` trains."""
RECURRENT_STATE = {"h_in": "h_out", "c_in": "c_out"}
"""The state tensors of an exported recurrent PPO (``[agent] state = ...``)."""
EXTRA = 'pip install "timegen[sb3]"'
CARTPOLE_ZOO = {
    "n_steps": 32, "batch_size": 256, "gae_lambda": 0.8, "gamma": 0.98, "n_epochs": 20,
    "ent_coef": 0.0, "learning_rate": ("linear", 1e-3), "clip_range": ("linear", 0.2),
}  # fmt: skip
"""RL Baselines3 Zoo, ``hyperparams/ppo.yml``, ``CartPole-v1`` (with ``n_envs: 8`` and
``n_timesteps: 1e5``); ``lin_X`` is a rate decaying linearly from X to 0."""
CARTPOLE_ZOO_TIMESTEPS = 100_000
"""The zoo's CartPole-v1 budget (the budget of the board's PPO and recurrent-PPO rows)."""
LSTM_HIDDEN = 64
"""Units of recurrent PPO's LSTM on CartPole: smaller than sb3-contrib's default (256) for a
4-dim observation, chosen before any result to keep a run's training time affordable on two
cores."""


@dataclass
class RLConfig:
    """One Stable-Baselines3 training run."""

    algo: Literal["ppo", "recurrent-ppo", "sac"]
    """The algorithm: ppo (MLP), recurrent-ppo (LSTM, sb3-contrib) or sac (Box actions)."""
    env: str
    """The timegen id to train on, e.g. timegen/CartPole-v1."""
    horizon: int
    """The training horizon H: every training episode is truncated at step H."""
    seed: int = 0
    """Seed of the algorithm (network init, sampling) and of the training envs."""
    timesteps: int = CARTPOLE_ZOO_TIMESTEPS
    """Environment steps to train for (the zoo's CartPole budget by default)."""
    out: str = "runs/rl"
    """Folder for ALGO-hH-sS.onnx, .zip (the SB3 model) and .json (what was run)."""
    n_envs: int = 0
    """Parallel training envs (0: the algorithm's default, 8 for PPO, 1 for SAC)."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Hyperparameters that override :func:`hyperparameters` (from Python only)."""

    @property
    def stem(self) -> str:
        """The files' name without suffix, e.g. ``ppo-h100-s0``."""
        return f"{self.algo}-h{self.horizon}-s{self.seed}"

    def paths(self) -> tuple[Path, Path, Path]:
        """The ONNX, SB3 model and record files of this run."""
        base = Path(self.out) / self.stem
        return base.with_suffix(".onnx"), base.with_suffix(".zip"), base.with_suffix(".json")


def _sb3() -> Any:
    """The stable_baselines3 module, or an ImportError naming the extra."""
    try:
        import stable_baselines3  # deferred: the optional extra timegen[sb3] (torch)
    except ImportError as exc:
        raise ImportError(f"timegen train-rl needs Stable-Baselines3: {EXTRA} ({exc})") from None
    return stable_baselines3


def algorithm_class(algo: str) -> Any:
    """The SB3 class of ``algo`` (:data:`ALGOS`)."""
    sb3 = _sb3()
    if algo == "ppo":
        return sb3.PPO
    if algo == "sac":
        return sb3.SAC
    if algo == "recurrent-ppo":
        try:
            from sb3_contrib import RecurrentPPO  # deferred: the optional extra timegen[sb3]
        except ImportError as exc:
            raise ImportError(f"recurrent-ppo needs sb3-contrib: {EXTRA} ({exc})") from None
        return RecurrentPPO
    raise ValueError(f"unknown algorithm {algo!r}; choose from {', '.join(ALGOS)}")


def hyperparameters(algo: str, env_id: str) -> dict[str, Any]:
    """The algorithm's keyword arguments: the zoo's CartPole-v1 set for PPO and recurrent PPO
    on a CartPole task, otherwise SB3's defaults (an empty dict); ``n_envs`` included."""
    cartpole = get_task(env_id).trained_on == "timegen/CartPole-v1"
    if algo == "ppo":
        return {"n_envs": 8, **(CARTPOLE_ZOO if cartpole else {})}
    if algo == "recurrent-ppo":
        lstm = {"policy_kwargs": {"lstm_hidden_size": LSTM_HIDDEN}} if cartpole else {}
        return {"n_envs": 8, **(CARTPOLE_ZOO if cartpole else {}), **lstm}
    return {"n_envs": 1}


def _schedule(value: Any) -> Any:
    """``("linear", x)`` -> SB3's schedule from x (progress 1) to 0; anything else as is."""
    if isinstance(value, tuple) and value[0] == "linear":
        start = float(value[1])
        return lambda progress: progress * start
    return value


def make_envs(config: RLConfig, n_envs: int) -> Any:
    """``n_envs`` training envs ``gym.make(env, horizon=H)``, seeded ``seed + i``."""
    from stable_baselines3.common.env_util import make_vec_env  # deferred: timegen[sb3]

    task = get_task(config.env)
    return make_vec_env(lambda: gym.make(task.id, horizon=config.horizon), n_envs=n_envs,
                        seed=config.seed)  # fmt: skip


@dataclass
class TrainingEpisodes:
    """How the training episodes ended: ``ended`` in all, ``truncated`` of them at H (the
    others terminated). None truncated: the training never reached H, so H did not shape it."""

    ended: int = 0
    truncated: int = 0


def train(config: RLConfig, progress: bool = True,
          episodes: TrainingEpisodes | None = None) -> Any:  # fmt: skip
    """Train one agent of ``config`` (seeded, one torch thread) and return the SB3 model;
    ``episodes``, when given, counts how the training episodes ended."""
    cls = algorithm_class(config.algo)  # first: a missing extra is an ImportError naming it
    import torch  # deferred: the optional extra timegen[sb3]
    from stable_baselines3.common.callbacks import BaseCallback  # deferred: timegen[sb3]

    count = episodes if episodes is not None else TrainingEpisodes()

    class _Bar(BaseCallback):
        """A tqdm bar of the environment steps taken; counts the episodes that ended."""

        def _on_training_start(self) -> None:
            self.bar = tqdm(total=config.timesteps, desc=config.stem, unit="step",
                            disable=not progress, dynamic_ncols=True)  # fmt: skip

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                count.ended += int(done)
                count.truncated += int(bool(done and info.get("TimeLimit.truncated", False)))
            self.bar.n = min(self.num_timesteps, config.timesteps)
            self.bar.refresh() if self.n_calls % 64 == 0 else None
            return True

        def _on_training_end(self) -> None:
            self.bar.n = min(self.num_timesteps, config.timesteps)
            self.bar.close()

    torch.set_num_threads(1)
    params = {**hyperparameters(config.algo, config.env), **config.extra}
    n_envs = config.n_envs or params.pop("n_envs")
    params.pop("n_envs", None)
    params = {k: _schedule(v) for k, v in params.items()}
    policy = {"ppo": "MlpPolicy", "sac": "MlpPolicy", "recurrent-ppo": "MlpLstmPolicy"}
    model = cls(policy[config.algo], make_envs(config, n_envs), seed=config.seed, device="cpu",
                verbose=0, **params)  # fmt: skip
    model.learn(total_timesteps=config.timesteps, callback=_Bar())
    return model


def _modules(model: Any) -> Any:
    """The torch module of ``model``'s deterministic policy under timegen's conventions."""
    import torch  # deferred: the optional extra timegen[sb3]
    from stable_baselines3.common.policies import BaseModel  # deferred: timegen[sb3]

    class Policy(torch.nn.Module):
        def __init__(self, policy: Any) -> None:
            super().__init__()
            self.policy = policy  # a submodule: its weights are the model's, not constants

        def features(self, obs: torch.Tensor) -> torch.Tensor:
            return BaseModel.extract_features(self.policy, obs, self.policy.pi_features_extractor)

        def head(self, latent: torch.Tensor) -> torch.Tensor:
            return self.policy.action_net(self.policy.mlp_extractor.forward_actor(latent))

    class Mlp(Policy):
        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return self.head(self.features(obs))

    class Lstm(Policy):
        def forward(self, obs: torch.Tensor, h_in: torch.Tensor, c_in: torch.Tensor) -> Any:
            hidden = (h_in.transpose(0, 1).contiguous(), c_in.transpose(0, 1).contiguous())
            out, (h, c) = self.policy.lstm_actor(self.features(obs).unsqueeze(0), hidden)
            return self.head(out.squeeze(0)), h.transpose(0, 1), c.transpose(0, 1)

    class Sac(Policy):
        def __init__(self, policy: Any, space: gym.spaces.Box) -> None:
            super().__init__(policy)
            self.register_buffer("low", torch.as_tensor(space.low, dtype=torch.float32))
            self.register_buffer("high", torch.as_tensor(space.high, dtype=torch.float32))

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            mean, _, _ = self.policy.actor.get_action_dist_params(obs)
            return self.low + 0.5 * (torch.tanh(mean) + 1.0) * (self.high - self.low)

    name = model.__class__.__name__
    if name == "SAC":
        return Sac(model.policy, model.action_space)
    return Lstm(model.policy) if name == "RecurrentPPO" else Mlp(model.policy)


def export_onnx(model: Any, path: Path) -> dict[str, str]:
    """Write ``model``'s deterministic policy to ``path`` (:mod:`timegen.onnx_policy`'s
    conventions, a dynamic batch axis, opset 17); returns its state names (``{}`` for a
    feedforward policy)."""
    import torch  # deferred: the optional extra timegen[sb3]

    module = _modules(model).eval()
    obs = torch.zeros((1, observation_size(model.observation_space)), dtype=torch.float32)
    recurrent = model.__class__.__name__ == "RecurrentPPO"
    state = RECURRENT_STATE if recurrent else {}
    args: tuple[torch.Tensor, ...] = (obs,)
    if recurrent:
        lstm = model.policy.lstm_actor
        zeros = torch.zeros((1, lstm.num_layers, lstm.hidden_size), dtype=torch.float32)
        args = (obs, zeros, zeros.clone())
    inputs, outputs = ["obs", *state], ["action", *state.values()]
    path.parent.mkdir(parents=True, exist_ok=True)
    with torch.no_grad():
        torch.onnx.export(module, args, str(path), input_names=inputs, output_names=outputs,
                          dynamic_axes={name: {0: "batch"} for name in inputs + outputs},
                          opset_version=17, dynamo=False)  # fmt: skip
    return dict(state)


class ExportMismatch(RuntimeError):
    """The exported ONNX policy does not act as the SB3 model does."""


def sample_observations(config: RLConfig, model: Any, lifetimes: int = 8,
                        steps: int = 200) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Observations ``(steps, lifetimes, obs_dim)`` of the model acting on the training env
    (seeds away from training's), and a mask of the steps before each lifetime ended."""
    task = get_task(config.env)
    envs = [gym.make(task.id, horizon=config.horizon) for _ in range(lifetimes)]
    obs = np.stack([e.reset(seed=10_000 + config.seed * 100 + i)[0] for i, e in enumerate(envs)])
    seen = np.zeros((steps, lifetimes, obs.shape[1]), np.float32)
    alive = np.ones((steps, lifetimes), bool)
    done = np.zeros(lifetimes, bool)
    state, starts = None, np.ones(lifetimes, bool)
    for t in range(steps):
        seen[t], alive[t] = obs, ~done
        actions, state = model.predict(obs, state=state, episode_start=starts, deterministic=True)
        starts = np.zeros(lifetimes, bool)
        for i, env in enumerate(envs):
            if not done[i]:
                o, _, terminated, truncated, _ = env.step(actions[i])
                obs[i], done[i] = o, terminated or truncated
    for env in envs:
        env.close()
    return seen, alive


def check_export(model: Any, path: Path, state: dict[str, str], observations: np.ndarray,
                 alive: np.ndarray, tie: float = 1e-4) -> dict[str, Any]:  # fmt: skip
    """Step the SB3 model and the ONNX file (through :class:`~timegen.onnx_policy.OnnxPolicy`,
    as scoring runs it) on the same observations ``(steps, n, obs_dim)``; raise
    :class:`ExportMismatch` when an action differs where ``alive``. A discrete action may
    differ only where the ONNX logits' best two are within ``tie`` (float rounding); a Box
    action by at most ``tie``.

    A recurrent policy is checked one step at a time: the ONNX policy gets SB3's own state
    before each step, so the check compares the two functions (obs, state) -> (action,
    state). Run free, two float32 implementations of a chaotic LSTM part ways after ~100
    steps however exact the export (``recurrent-ppo-h400-s2``: its float32 and float64
    logits differ by 1e-7 at step 0, 4e-4 at step 100 and 1.0 at step 199). The free-running
    ONNX policy's disagreements with SB3 are counted beside (``free_running_disagreements``),
    not refused."""
    steps, n, obs_dim = observations.shape
    space = model.action_space
    policy = OnnxPolicy(path, obs_dim, action_spec(space), state)
    forced, free = policy.batched(n), policy.batched(n)
    forced.reset(list(range(n)))
    free.reset(list(range(n)))
    sb3_state, starts = None, np.ones(n, bool)
    compared = ties = free_running = 0
    worst = 0.0
    for t in range(steps):
        if sb3_state is not None:  # SB3's (h, c): [layers, n, hidden]; ONNX's: [n, layers, hidden]
            forced.states = [np.ascontiguousarray(np.swapaxes(s, 0, 1), np.float32)
                             for s in sb3_state]  # fmt: skip
        raw, *_ = policy.run(observations[t], forced.states)
        expected, sb3_state = model.predict(observations[t], state=sb3_state, episode_start=starts,
                                            deterministic=True)  # fmt: skip
        starts = np.zeros(n, bool)
        got = forced.act(observations[t])
        live = alive[t]
        compared += int(live.sum())
        if isinstance(space, gym.spaces.Discrete):
            expected = np.asarray(expected).reshape(n)
            free_running += int((live & (free.act(observations[t]) != expected)).sum())
            top = np.sort(raw, axis=1)[:, -2:] if raw.ndim == 2 else None
            margin = np.full(n, np.inf) if top is None else top[:, 1] - top[:, 0]
            differ = live & (expected != got)
            if (differ & (margin > tie)).any():
                i = int(np.flatnonzero(differ & (margin > tie))[0])
                raise ExportMismatch(f"{path.name}: at step {t}, lifetime {i}, SB3 acts "
                                     f"{expected[i]} and the ONNX policy {got[i]} (logits "
                                     f"{raw[i].tolist()})")  # fmt: skip
            ties += int(differ.sum())
        else:
            gap = np.abs(np.asarray(expected, np.float64).reshape(got.shape) - got)[live]
            worst = max(worst, float(gap.max(initial=0.0)))
            if worst > tie:
                raise ExportMismatch(f"{path.name}: at step {t} SB3's and the ONNX policy's "
                                     f"actions differ by {worst:.3g} (> {tie:g})")  # fmt: skip
    return {"compared": compared, "ties": ties, "max_abs_difference": worst,
            "free_running_disagreements": free_running}  # fmt: skip


def versions() -> dict[str, str]:
    """The versions of what trained and exported a run."""
    import sb3_contrib  # deferred: the optional extra timegen[sb3]
    import torch  # deferred: the optional extra timegen[sb3]

    return {"timegen": __version__, "stable_baselines3": _sb3().__version__,
            "sb3_contrib": sb3_contrib.__version__, "torch": torch.__version__,
            "python": platform.python_version()}  # fmt: skip


def train_and_export(config: RLConfig, progress: bool = True,
                     log: Callable[[str], None] = print) -> Path:  # fmt: skip
    """Train, export, check and record one run (:meth:`RLConfig.paths`); a run whose ONNX
    file exists is skipped (so a batch of runs resumes). Returns the ONNX file."""
    onnx_path, model_path, record_path = config.paths()
    if onnx_path.exists():
        log(f"{onnx_path}: exists, skipped")
        return onnx_path
    start = time.perf_counter()
    episodes = TrainingEpisodes()
    model = train(config, progress, episodes)
    trained = time.perf_counter() - start
    model.save(model_path)
    temporary = onnx_path.with_suffix(".onnx.part")
    state = export_onnx(model, temporary)
    check = check_export(model, temporary, state, *sample_observations(config, model))
    record = {"config": {k: v for k, v in asdict(config).items() if k != "out"},
              "hyperparameters": {k: str(v) for k, v in hyperparameters(
                  config.algo, config.env).items()} | {k: str(v) for k, v in config.extra.items()},
              "state": state, "check": check, "training_episodes": asdict(episodes),
              "train_seconds": round(trained, 1),
              "versions": versions()}  # fmt: skip
    record_path.write_text(json.dumps(record, indent=2) + "\n")
    temporary.replace(onnx_path)  # last: its existence says the run is complete
    log(
        f"{onnx_path}: trained {config.timesteps:,} steps in {trained:.0f} s; ONNX = SB3 on "
        f"{check['compared']:,} sample observations ({check['ties']} near-ties; run free, "
        f"{check['free_running_disagreements']:,} actions differ); {episodes.truncated:,} of "
        f"{episodes.ended:,} training episodes reached H"
    )
    return onnx_path


__all__ = [
    "ALGOS",
    "CARTPOLE_ZOO",
    "CARTPOLE_ZOO_TIMESTEPS",
    "LSTM_HIDDEN",
    "RECURRENT_STATE",
    "ExportMismatch",
    "RLConfig",
    "TrainingEpisodes",
    "algorithm_class",
    "check_export",
    "export_onnx",
    "hyperparameters",
    "sample_observations",
    "train",
    "train_and_export",
]
