"""timegen's MuJoCo tasks: Gymnasium's MuJoCo v5 environments with timegen's horizons.

The scalar entry points build Gymnasium's own environment classes directly (not through
``gym.make``, so no ``TimeLimit`` is added) and wrap them with
:func:`timegen.wrappers.apply_horizon`; dynamics, rewards and termination are Gymnasium's.
Gymnasium v5 terminates each of them one way, when it is "unhealthy", so a terminated
lifetime's ``end`` is ``unhealthy`` (the task table's only cause of each).

:class:`AntVectorEnv` steps a population of Ants in one ``mujoco.batch.Batch`` call on a
thread pool and reproduces Gymnasium's Ant-v5 bit for bit (see its docstring). It stays
beside the scalar factories, past the ~400-line guide, because both must apply the same
model setup, reward key and lifetime counting, and a test holds them equal.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.envs.mujoco.ant_v5 import AntEnv
from gymnasium.envs.mujoco.hopper_v5 import HopperEnv
from gymnasium.envs.mujoco.inverted_double_pendulum_v5 import InvertedDoublePendulumEnv
from gymnasium.envs.mujoco.inverted_pendulum_v5 import InvertedPendulumEnv
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from timegen import ends
from timegen.envs import ANT, HOPPER, INVERTED_DOUBLE_PENDULUM, INVERTED_PENDULUM
from timegen.envs.compiled import count_steps, reset_all
from timegen.horizon import (
    DEFAULT_MAX_LIFETIME,
    HorizonArg,
    check_horizon,
    check_max_lifetime,
    is_truncated,
    per_env_horizons,
    step_limits,
)
from timegen.perturbations import Perturbation
from timegen.recording import LifetimeCounters
from timegen.wrappers import apply_horizon

SeedArg = int | Sequence[int | None] | None

ANT_REWARD_KEY = ANT.fitness_key
"""The ``info`` key whose sum is an Ant lifetime's recorded return (its forward progress):
the task table's fitness key, so training and scoring sum the same reward."""


(ANT_END_CAUSE,) = ANT.end_causes
"""Why an Ant lifetime terminates, the task table's only cause (``unhealthy``): the vector
Ant names it without asking (unpacking fails if the table gives the Ant a second one)."""


def make_ant(
    horizon: int | None = 1000,
    max_lifetime: int = DEFAULT_MAX_LIFETIME,
    training_horizon: int | None = None,
    perturbation: str | Perturbation | None = None,
    **kwargs: Any,
) -> gym.Env:
    """``timegen/Ant-v5``: Gymnasium's MuJoCo Ant-v5, scored as a *reward task*.

    ## Description
    Gymnasium's ``AntEnv`` (v5) unchanged: a quadruped (torso on a free joint, four
    two-link legs, eight hinge motors) that should walk in the +x direction. Each step
    applies the action for ``frame_skip=5`` MuJoCo steps of 0.01 s (RK4), so dt = 0.05 s.

    ## Observation / Action Space
    ``Box(105,)`` float64: torso z and orientation, joint angles (13, x/y excluded), all
    velocities (14) and the clipped external contact forces ``cfrc_ext`` of the 13 non-world
    bodies (78). ``Box(-1, 1, (8,), float32)``: hinge torques.

    ## Rewards
    ``reward = reward_forward + reward_survive + reward_ctrl + reward_contact``, each term
    reported in ``info``:

    - ``info["reward_forward"]``: forward progress, (x_after - x_before) / dt of the torso.
      **This is the task's fitness** (``Task.fitness_key``): summed over a lifetime it is the
      distance walked divided by dt.
    - ``info["reward_survive"]``: +1 per step while healthy. It grows linearly with time
      whatever the gait, so a standing Ant scores it too: never read it as locomotion.
    - ``info["reward_ctrl"]`` = -0.5 |a|^2 and ``info["reward_contact"]`` = -5e-4 |F_c|^2.

    ``info`` also holds ``x_position``, ``y_position``, ``distance_from_origin``,
    ``x_velocity`` and ``y_velocity``.

    ## Episode End
    Terminated when the torso height leaves [0.2, 1.0] or the state is not finite
    (Gymnasium's ``terminate_when_unhealthy``). Truncation is timegen's: at the training
    horizon, or at ``max_lifetime`` when uncapped (censored).

    The lifetime record in ``info["timegen"]`` sums ``info["reward_forward"]`` (forward
    progress) rather than the reward, so its returns, checkpoints and the retention
    metrics measure locomotion, not the survival bonus.

    ## Arguments
    ``horizon`` (default 1000), ``max_lifetime`` (default 10,000,000), ``training_horizon``,
    ``perturbation`` (a spec string, :mod:`timegen.perturbations`; Ant kinds:
    ``leg_disabled``, ``leg_shortened``, ``body_mass``, ``actuator_gain``, sensor kinds);
    any other keyword goes to Gymnasium's ``AntEnv`` (``ctrl_cost_weight``,
    ``healthy_z_range``, ``reset_noise_scale``, ...).

    ## Version History
    - v5: Gymnasium MuJoCo Ant-v5 (mujoco >= 2.3.3); timegen horizon semantics.
    """
    return apply_horizon(
        AntEnv(**kwargs),
        horizon,
        max_lifetime,
        training_horizon,
        reward_key=ANT_REWARD_KEY,
        perturbation=perturbation,
        task=ANT.id,
    )


def make_inverted_pendulum(
    horizon: int | None = 1000,
    max_lifetime: int = DEFAULT_MAX_LIFETIME,
    training_horizon: int | None = None,
    perturbation: str | Perturbation | None = None,
    **kwargs: Any,
) -> gym.Env:
    """``timegen/InvertedPendulum-v5``: Gymnasium's MuJoCo InvertedPendulum-v5, a *lifespan task*.

    ## Description
    Gymnasium's ``InvertedPendulumEnv`` (v5) unchanged: a pole hinged on a cart that slides
    on a rail; the cart is pushed to keep the pole upright.

    ## Observation / Action Space
    ``Box(4,)`` float64: cart position, pole angle, their velocities.
    ``Box(-3, 3, (1,), float32)``: force on the cart.

    ## Rewards
    +1 for every step on which the pole is upright (|angle| <= 0.2 rad).

    ## Episode End
    Terminated when |pole angle| > 0.2 rad or the state is not finite. Truncation is
    timegen's: at the training horizon, or at ``max_lifetime`` when uncapped (censored).

    ## Arguments
    ``horizon`` (default 1000), ``max_lifetime`` (default 10,000,000), ``training_horizon``,
    ``perturbation`` (a spec string, :mod:`timegen.perturbations`: ``body_mass``,
    ``actuator_gain``, sensor kinds); other keywords go to Gymnasium's
    ``InvertedPendulumEnv`` (``reset_noise_scale``, ...).

    ## Version History
    - v5: Gymnasium MuJoCo InvertedPendulum-v5; timegen horizon semantics.
    """
    return apply_horizon(
        InvertedPendulumEnv(**kwargs),
        horizon,
        max_lifetime,
        training_horizon,
        perturbation=perturbation,
        task=INVERTED_PENDULUM.id,
    )


def make_inverted_double_pendulum(
    horizon: int | None = 1000,
    max_lifetime: int = DEFAULT_MAX_LIFETIME,
    training_horizon: int | None = None,
    perturbation: str | Perturbation | None = None,
    **kwargs: Any,
) -> gym.Env:
    """``timegen/InvertedDoublePendulum-v5``: Gymnasium's v5 double pendulum, a *lifespan task*.

    ## Description
    Gymnasium's ``InvertedDoublePendulumEnv`` (v5) unchanged: two poles in series on a
    sliding cart, balanced by pushing the cart.

    ## Observation / Action Space
    ``Box(9,)`` float64: cart position, sines and cosines of the two angles, velocities and
    the cart's constraint force. ``Box(-1, 1, (1,), float32)``: force on the cart.

    ## Rewards
    ``alive_bonus`` (10) minus a distance penalty (tip away from upright) minus a velocity
    penalty, per step; see Gymnasium's documentation.

    ## Episode End
    Terminated when the tip of the second pole is at height <= 1 m. Truncation is timegen's:
    at the training horizon, or at ``max_lifetime`` when uncapped (censored).

    ## Arguments
    ``horizon`` (default 1000), ``max_lifetime`` (default 10,000,000), ``training_horizon``,
    ``perturbation`` (a spec string, :mod:`timegen.perturbations`: ``body_mass``,
    ``actuator_gain``, sensor kinds); other keywords go to Gymnasium's
    ``InvertedDoublePendulumEnv``.

    ## Version History
    - v5: Gymnasium MuJoCo InvertedDoublePendulum-v5; timegen horizon semantics.
    """
    return apply_horizon(
        InvertedDoublePendulumEnv(**kwargs),
        horizon,
        max_lifetime,
        training_horizon,
        perturbation=perturbation,
        task=INVERTED_DOUBLE_PENDULUM.id,
    )


def make_hopper(
    horizon: int | None = 1000,
    max_lifetime: int = DEFAULT_MAX_LIFETIME,
    training_horizon: int | None = None,
    perturbation: str | Perturbation | None = None,
    **kwargs: Any,
) -> gym.Env:
    """``timegen/Hopper-v5``: Gymnasium's MuJoCo Hopper-v5, a *lifespan task*.

    ## Description
    Gymnasium's ``HopperEnv`` (v5) unchanged: a planar one-legged robot (torso, thigh, leg,
    foot) that hops forward.

    ## Observation / Action Space
    ``Box(11,)`` float64: torso height and angles (x excluded), velocities.
    ``Box(-1, 1, (3,), float32)``: thigh, leg and foot torques.

    ## Rewards
    ``healthy_reward`` (1 per healthy step) + forward velocity - 1e-3 |a|^2, with the terms
    in ``info`` (``reward_survive``, ``reward_forward``, ``reward_ctrl``).

    ## Episode End
    Terminated when the hopper falls: torso height outside (0.7, inf), torso angle outside
    (-0.2, 0.2) or a state element outside (-100, 100). Truncation is timegen's: at the
    training horizon, or at ``max_lifetime`` when uncapped (censored).

    ## Arguments
    ``horizon`` (default 1000), ``max_lifetime`` (default 10,000,000), ``training_horizon``,
    ``perturbation`` (a spec string, :mod:`timegen.perturbations`: ``body_mass``,
    ``actuator_gain``, sensor kinds); other keywords go to Gymnasium's ``HopperEnv``
    (``healthy_z_range``, ...).

    ## Version History
    - v5: Gymnasium MuJoCo Hopper-v5; timegen horizon semantics.
    """
    return apply_horizon(
        HopperEnv(**kwargs),
        horizon,
        max_lifetime,
        training_horizon,
        perturbation=perturbation,
        task=HOPPER.id,
    )


def per_env_seeds(seed: SeedArg, num_envs: int) -> list[int | None]:
    """Per-environment seeds, Gymnasium's ``SyncVectorEnv`` convention: env i gets seed + i."""
    if seed is None:
        return [None] * num_envs
    if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
        return [int(seed) + i for i in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"seed must be an int, None or {num_envs} values; got {len(seeds)}")
    return seeds


def _batch_class() -> type:
    """``mujoco.batch.Batch`` (mujoco >= 4), with an error that says so on older versions."""
    try:
        from mujoco.batch import Batch  # deferred: only the vector Ant steps in batches
    except ImportError as err:
        raise ImportError(
            f"AntVectorEnv needs mujoco >= 4 (mujoco.batch); found mujoco {mujoco.__version__}:"
            ' pip install "mujoco>=4"'
        ) from err
    return Batch


class AntVectorEnv(VectorEnv):
    """``num_envs`` Gymnasium Ant-v5 simulations stepped in one ``mujoco.batch.Batch`` call.

    Built by ``gym.make_vec("timegen/Ant-v5", num_envs=N, horizon=..., max_lifetime=...)``.

    **Identical to Gymnasium.** Observations, rewards, termination and the Ant ``info``
    keys (with their ``_key`` masks) are bit for bit those of
    ``SyncVectorEnv([AntEnv() ...], autoreset_mode=NEXT_STEP)`` with Gymnasium's
    ``AntEnv`` (v5), for the same actions and seeds. The batch runs plain ``mj_step`` on
    one ``MjData`` per simulation (``persistent=True``: its state rows include the
    solver warmstart), so the physics is Gymnasium's; afterwards ``mj_rnePostConstraint``
    runs on a copy of each simulation's data for ``cfrc_ext`` (observation and contact
    cost), as Gymnasium's ``MujocoEnv`` does after ``mj_step``. The forward reward reads the
    torso's ``xpos`` the batch copies out after every call: like ``data.body().xpos``
    after ``mj_step`` it holds the kinematics of the last RK4 stage, not of the new state.

    (``mujoco.rollout`` cannot be exact here: its state rows, ``mjSTATE_FULLPHYSICS``,
    omit ``qacc_warmstart``, so the solver's warm start is lost between calls and the
    trajectories drift from Gymnasium's by ~1e-5 within 100 steps. ``mujoco.batch`` is a
    submodule of mujoco 4: ``import mujoco.batch``.)

    **Seeding.** Each environment has its own generator. ``reset(seed=s)`` seeds
    environment i with ``s + i`` (a list seeds each one), so environment i draws exactly
    the reset noise of ``AntEnv().reset(seed=s + i)`` and of its later resets.

    **Horizons.** ``horizon`` is an int >= 1, None (uncapped: truncated only at
    ``max_lifetime``, censored), or one such value per environment. Termination is the
    Ant's own (unhealthy torso height).

    **Autoreset** is ``NEXT_STEP``: the step after an episode ends resets that environment,
    returns its reset observation, reward 0, and only the reset ``info`` keys
    (``x_position``, ``y_position``, ``distance_from_origin``). When episodes end,
    ``info["timegen"]`` holds each lifetime's record, the one the scalar id's recorder gives
    (:mod:`timegen.lifetimes`; returns sum ``info["reward_forward"]``, split at
    ``training_horizon`` or the env's horizon; ``end``: ``unhealthy``, ``horizon`` or
    ``max_lifetime``), in an object array valid where the mask ``info["_timegen"]`` is True.

    ``nthread`` threads (including the caller's; 0: one per CPU) run the simulations.
    ``training_horizon`` is recorded for the scorer, as on the scalar id. Other keywords go
    to Gymnasium's ``AntEnv`` (``ctrl_cost_weight``, ``healthy_z_range``, ...); rendering
    is not supported. ``reset`` takes no options.
    """

    metadata = {  # noqa: RUF012 (Gymnasium's convention: a class-level dict)
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        horizon: HorizonArg = 1000,
        max_lifetime: int = DEFAULT_MAX_LIFETIME,
        training_horizon: int | None = None,
        nthread: int = 0,
        **ant_kwargs: Any,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int; got {num_envs!r}")
        if ant_kwargs.get("render_mode") is not None:
            raise ValueError("AntVectorEnv does not render; use the scalar timegen/Ant-v5")
        if ant_kwargs.pop("perturbation", None) is not None:
            raise ValueError(
                "AntVectorEnv does not apply perturbations (its simulations share one model); "
                "use the scalar timegen/Ant-v5 with perturbation=..., or "
                'gym.make_vec(..., vectorization_mode="sync")'
            )
        self.num_envs = num_envs
        self.max_lifetime = check_max_lifetime(max_lifetime)
        self.horizons = per_env_horizons(horizon, num_envs)
        self.training_horizon = check_horizon(training_horizon)
        self.limits = step_limits(self.horizons, self.max_lifetime)
        self.truncations = np.array([ends.truncation_end(h) for h in self.horizons], dtype=object)
        """Each simulation's ``end`` when it truncates (:func:`timegen.ends.truncation_end`)."""
        self._counts = LifetimeCounters(
            [self.training_horizon or h for h in self.horizons], int(self.limits.max())
        )
        self._init_ant(AntEnv(**ant_kwargs))
        self.single_observation_space = self._ant.observation_space
        self.single_action_space = self._ant.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = None

        self._batch = _batch_class()(self.model, num_envs, nthread=nthread, persistent=True)
        self._qpos = self._batch.bind("qpos")
        self._qvel = self._batch.bind("qvel")
        self._ctrl = self._batch.bind("ctrl")
        self._xpos = self._batch.bind("xpos")
        self._cfrc_ext = self._batch.bind("cfrc_ext")
        self._scratch = mujoco.MjData(self.model)
        self._generators = [seeding.np_random()[0] for _ in range(num_envs)]
        self._xy_before = np.zeros((num_envs, 2))
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._autoreset = np.zeros(num_envs, dtype=bool)

    def _init_ant(self, ant: AntEnv) -> None:
        """Take the model and parameters of a Gymnasium ``AntEnv`` (so defaults cannot drift)."""
        self._ant = ant
        self.model = ant.model
        self.frame_skip = ant.frame_skip
        self.dt = ant.dt
        self.init_qpos = ant.init_qpos.copy()
        self.init_qvel = ant.init_qvel.copy()
        self._main_body = self.model.body(ant._main_body).id
        self._forward_reward_weight = ant._forward_reward_weight
        self._ctrl_cost_weight = ant._ctrl_cost_weight
        self._contact_cost_weight = ant._contact_cost_weight
        self._healthy_reward = ant._healthy_reward
        self._terminate_when_unhealthy = ant._terminate_when_unhealthy
        self._healthy_z_range = ant._healthy_z_range
        self._contact_force_range = ant._contact_force_range
        self._reset_noise_scale = ant._reset_noise_scale
        self._exclude_xy = ant._exclude_current_positions_from_observation
        self._include_cfrc_ext = ant._include_cfrc_ext_in_observation

    # ---------------------------------------------------------------- reset

    def reset(
        self, *, seed: SeedArg = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every environment; ``seed=s`` seeds environment i with ``s + i``."""
        if options:
            raise ValueError(f"AntVectorEnv.reset takes no options; got {options!r}")
        for i, env_seed in enumerate(per_env_seeds(seed, self.num_envs)):
            if env_seed is not None:  # None keeps the generator, as Env.reset does
                self._generators[i] = seeding.np_random(env_seed)[0]
        ids = np.arange(self.num_envs)
        forces = self._reset_sims(ids)
        self._steps[:] = 0
        reset_all(ids, *self._counts.resetting)
        self._autoreset[:] = False
        obs = self._observation(ids, forces)
        return obs, self._position_info(np.ones(self.num_envs, dtype=bool))

    def _reset_sims(self, ids: np.ndarray) -> np.ndarray:
        """Gymnasium's ``AntEnv.reset`` on simulations ``ids``; return their ``cfrc_ext``."""
        batch = self._batch
        batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        scale = self._reset_noise_scale
        nq, nv = self.model.nq, self.model.nv
        for i in ids:
            rng = self._generators[i]
            self._qpos[i] = self.init_qpos + rng.uniform(low=-scale, high=scale, size=nq)
            self._qvel[i] = self.init_qvel + scale * rng.standard_normal(nv)
        batch.forward(ids)  # mj_forward, as MujocoEnv.set_state
        self._xy_before[ids] = self._xpos[ids, self._main_body, :2]
        return self._cfrc_ext[ids]

    # ----------------------------------------------------------------- step

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every environment; those that ended on the previous step reset instead."""
        actions = np.asarray(actions)
        if actions.shape != self.action_space.shape:
            raise ValueError(
                f"actions must have shape {self.action_space.shape}; got {actions.shape}"
            )
        stepping = ~self._autoreset
        step_ids = np.flatnonzero(stepping)
        reset_ids = np.flatnonzero(self._autoreset)
        n = self.num_envs
        obs = np.empty((n, *self.single_observation_space.shape))
        reward = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        info: dict[str, Any] = {}
        if step_ids.size:
            forces = self._step_sims(step_ids, actions[step_ids])
            obs[step_ids] = self._observation(step_ids, forces)
            terms = self._reward_terms(step_ids, actions[step_ids], forces)
            reward[step_ids] = terms.pop("reward")
            terminated[step_ids] = terms.pop("terminated")
            info = self._masked(terms, step_ids)
            self._steps[step_ids] += 1
            count_steps(step_ids, self._steps, info[ANT_REWARD_KEY], *self._counts.arguments)
        if reset_ids.size:
            obs[reset_ids] = self._observation(reset_ids, self._reset_sims(reset_ids))
            self._steps[reset_ids] = 0
            reset_all(reset_ids, *self._counts.resetting)
        truncated = stepping & is_truncated(self._steps, self.limits)
        info.update(self._position_info(np.ones(n, dtype=bool)))
        done = terminated | truncated
        if done.any():
            why = ends.ends_of(terminated, truncated, ANT_END_CAUSE, self.truncations)
            info["timegen"] = self._counts.records(done, self._steps, terminated, truncated, why)
            info["_timegen"] = done.copy()
        self._autoreset = done
        return obs, reward, terminated, truncated, info

    def _step_sims(self, ids: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """``frame_skip`` batched ``mj_step`` calls, then ``mj_rnePostConstraint`` per sim.

        Returns the raw ``cfrc_ext`` of simulations ``ids``, (len(ids), nbody, 6).
        """
        self._ctrl[ids] = actions
        self._batch.step(ids, nstep=self.frame_skip)
        forces = np.empty((len(ids), self.model.nbody, 6))
        get_data, rne = self._batch.get_data, mujoco.mj_rnePostConstraint
        model, scratch = self.model, self._scratch
        for k, i in enumerate(ids.tolist()):
            get_data(i, scratch)
            rne(model, scratch)
            forces[k] = scratch.cfrc_ext
        return forces

    def _observation(self, ids: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """``AntEnv._get_obs`` for simulations ``ids`` given their raw ``cfrc_ext``."""
        position = self._qpos[ids, 2:] if self._exclude_xy else self._qpos[ids]
        parts = [position, self._qvel[ids]]
        if self._include_cfrc_ext:
            clipped = np.clip(forces[:, 1:], *self._contact_force_range)
            parts.append(clipped.reshape(len(ids), -1))
        return np.concatenate(parts, axis=1)

    def _reward_terms(
        self, ids: np.ndarray, actions: np.ndarray, forces: np.ndarray
    ) -> dict[str, np.ndarray]:
        """``AntEnv.step``'s reward, termination and reward ``info`` for simulations ``ids``."""
        xy_before = self._xy_before[ids]
        xy_after = self._xpos[ids, self._main_body, :2]
        self._xy_before[ids] = xy_after
        xy_velocity = (xy_after - xy_before) / self.dt
        x_velocity = xy_velocity[:, 0]
        healthy = self._is_healthy(ids)
        forward_reward = x_velocity * self._forward_reward_weight
        healthy_reward = healthy * self._healthy_reward
        ctrl_cost = self._ctrl_cost_weight * np.sum(np.square(actions), axis=1)
        clipped = np.clip(forces, *self._contact_force_range)
        contact_cost = self._contact_cost_weight * np.sum(np.square(clipped), axis=(1, 2))
        return {
            "reward": (forward_reward + healthy_reward) - (ctrl_cost + contact_cost),
            "terminated": ~healthy & bool(self._terminate_when_unhealthy),
            "x_velocity": x_velocity,
            "y_velocity": xy_velocity[:, 1],
            "reward_forward": forward_reward,
            "reward_ctrl": -ctrl_cost,
            "reward_contact": -contact_cost,
            "reward_survive": healthy_reward,
        }

    def _is_healthy(self, ids: np.ndarray) -> np.ndarray:
        """``AntEnv.is_healthy``: finite state and torso height within ``healthy_z_range``."""
        qpos, qvel = self._qpos[ids], self._qvel[ids]
        min_z, max_z = self._healthy_z_range
        finite = np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1)
        return finite & (min_z <= qpos[:, 2]) & (qpos[:, 2] <= max_z)

    def _position_info(self, mask: np.ndarray) -> dict[str, np.ndarray]:
        """The position ``info`` keys every step and reset reports, for all environments."""
        xy = self._qpos[:, :2]
        return self._masked(
            {
                "x_position": xy[:, 0].copy(),
                "y_position": xy[:, 1].copy(),
                # np.linalg.norm of a vector is sqrt(x.dot(x)); vecdot runs the same dot
                # loop (norm(..., axis=1) sums squares instead and differs in the last bit)
                "distance_from_origin": np.sqrt(np.vecdot(xy, xy)),
            },
            np.flatnonzero(mask),
        )

    def _masked(self, values: dict[str, np.ndarray], ids: np.ndarray) -> dict[str, Any]:
        """``SyncVectorEnv``'s info layout: each key's values at ``ids``, zero elsewhere,
        and a ``_key`` mask of where it is present."""
        info: dict[str, Any] = {}
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[ids] = True
        for key, value in values.items():
            full = np.zeros(self.num_envs, dtype=value.dtype)
            full[ids] = value
            info[key], info[f"_{key}"] = full, mask.copy()
        return info

    def close_extras(self, **kwargs: Any) -> None:
        """Free the batch and the template Gymnasium env."""
        self._batch = None
        self._ant.close()
