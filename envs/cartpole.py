"""timegen's CartPole: Gymnasium's CartPole-v1 physics with timegen's horizon semantics.

The scalar environment *is* Gymnasium's ``CartPoleEnv`` (so the physics are identical by
construction); the vector environment is a numpy re-implementation of the same equations
that supports per-environment horizons and uncapped lifetimes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv as GymCartPoleEnv
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv as GymCartPoleVectorEnv
from gymnasium.vector import AutoresetMode

from timegen.horizon import DEFAULT_MAX_LIFETIME, check_horizon, check_max_lifetime


class CartPoleEnv(GymCartPoleEnv):
    """The cart-pole balancing task, as a *lifespan task* (episodes end by the pole falling).

    ## Description
    Gymnasium's ``CartPoleEnv`` unchanged: a pole hinged on a cart moving on a frictionless
    track, pushed left or right with a force of 10 N, Euler-integrated with tau = 0.02 s.

    ## Observation / Action Space
    ``Box(4,)``: cart position, cart velocity, pole angle, pole angular velocity (float32).
    ``Discrete(2)``: 0 pushes left, 1 pushes right.

    ## Rewards
    +1 for every step, including the step on which the pole falls.

    ## Episode End
    Terminated when |x| > 2.4 or |theta| > 12 degrees. Truncation is timegen's: at the
    training horizon, or at ``max_lifetime`` when uncapped (see ``timegen.horizon``).

    ## Arguments
    ``horizon`` (default 500), ``max_lifetime`` (default 10,000,000), ``training_horizon``
    and ``sutton_barto_reward`` (Gymnasium's option), passed through ``gym.make``.

    ## Version History
    - v1: Gymnasium CartPole-v1 physics; timegen horizon semantics.
    """


HorizonArg = int | None | Sequence[int | None]


class CartPoleVectorEnv(GymCartPoleVectorEnv):
    """``num_envs`` CartPoles stepped together in numpy, with per-environment horizons.

    Physics and random draws are those of Gymnasium's ``CartPoleVectorEnv`` (one generator
    for all environments, so the same seed and actions give the same numbers), but:

    - ``horizon`` is an int >= 1, None (uncapped), or one such value per environment;
    - an uncapped environment is truncated only at ``max_lifetime`` and reported censored;
    - step counters are int64, so lifetimes far beyond 2**31 steps are counted correctly.

    Autoreset is ``NEXT_STEP``: the step after an episode ends resets that environment and
    returns reward 0. When episodes end, ``info["timegen"]`` holds arrays ``lifespan``,
    ``terminated`` and ``censored``, valid where the mask ``info["_timegen"]`` is True.
    """

    metadata = {  # noqa: RUF012 (Gymnasium's convention: a class-level dict)
        "render_modes": ["rgb_array"],
        "render_fps": 50,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        horizon: HorizonArg = 500,
        max_lifetime: int = DEFAULT_MAX_LIFETIME,
        render_mode: str | None = None,
        sutton_barto_reward: bool = False,
        training_horizon: int | None = None,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int; got {num_envs!r}")
        self.max_lifetime = check_max_lifetime(max_lifetime)
        horizons = self._per_env_horizons(horizon, num_envs)
        self.horizons = horizons
        self.training_horizon = check_horizon(training_horizon)
        self.limits = np.array(
            [self.max_lifetime if h is None else h for h in horizons], dtype=np.int64
        )
        super().__init__(
            num_envs=num_envs,
            max_episode_steps=1,  # unused: truncation uses self.limits
            render_mode=render_mode,
            sutton_barto_reward=sutton_barto_reward,
        )
        self.steps = np.zeros(num_envs, dtype=np.int64)

    @staticmethod
    def _per_env_horizons(horizon: HorizonArg, num_envs: int) -> list[int | None]:
        if horizon is None or isinstance(horizon, int | np.integer) and not isinstance(
            horizon, bool
        ):
            return [check_horizon(horizon)] * num_envs
        if isinstance(horizon, Sequence) and not isinstance(horizon, str | bytes):
            if len(horizon) != num_envs:
                raise ValueError(
                    f"horizon must be one value or one per environment ({num_envs}); "
                    f"got {len(horizon)} values"
                )
            return [check_horizon(h) for h in horizon]
        return [check_horizon(horizon)]  # raises the standard error

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        assert self.state is not None, "Call reset before using step method."
        action = np.asarray(action)
        if action.shape != (self.num_envs,) or not (
            np.issubdtype(action.dtype, np.integer) and ((action == 0) | (action == 1)).all()
        ):
            raise ValueError(
                f"action must be an int array of shape ({self.num_envs},) with values in "
                f"{{0, 1}}; got {action!r}"
            )
        x, x_dot, theta, theta_dot = self.state
        force = np.sign(action - 0.5) * self.force_mag
        costheta = np.cos(theta)
        sintheta = np.sin(theta)
        temp = (force + self.polemass_length * np.square(theta_dot) * sintheta) / self.total_mass
        thetaacc = (self.gravity * sintheta - costheta * temp) / (
            self.length * (4.0 / 3.0 - self.masspole * np.square(costheta) / self.total_mass)
        )
        xacc = temp - self.polemass_length * thetaacc * costheta / self.total_mass
        x = x + self.tau * x_dot
        x_dot = x_dot + self.tau * xacc
        theta = theta + self.tau * theta_dot
        theta_dot = theta_dot + self.tau * thetaacc
        self.state = np.stack((x, x_dot, theta, theta_dot))

        terminated = (
            (x < -self.x_threshold)
            | (x > self.x_threshold)
            | (theta < -self.theta_threshold_radians)
            | (theta > self.theta_threshold_radians)
        )
        self.steps += 1
        truncated = self.steps >= self.limits
        if self._sutton_barto_reward:
            reward = -np.array(terminated, dtype=np.float32)
        else:
            reward = np.ones(self.num_envs, dtype=np.float32)

        prev_done = self.prev_done
        if prev_done.any():
            self.state[:, prev_done] = self.np_random.uniform(
                low=self.low, high=self.high, size=(4, int(prev_done.sum()))
            )
            self.steps[prev_done] = 0
            reward[prev_done] = 0.0
            terminated[prev_done] = False
            truncated[prev_done] = False

        done = terminated | truncated
        self.prev_done = done
        info: dict[str, Any] = {}
        if done.any():
            info["timegen"] = {
                "lifespan": np.where(done, self.steps, 0),
                "terminated": terminated.copy(),
                "censored": truncated & ~terminated,
            }
            info["_timegen"] = done.copy()
        return self.state.T.astype(np.float32), reward, terminated, truncated, info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = super().reset(seed=seed, options=options)
        self.steps = np.zeros(self.num_envs, dtype=np.int64)
        return obs, info
