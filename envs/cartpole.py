"""timegen's CartPole: Gymnasium's CartPole-v1 physics with timegen's horizon semantics.

The scalar environment *is* Gymnasium's ``CartPoleEnv`` (so the physics are identical by
construction); the vector environment steps the same equations, in the same operation
order, in one compiled (numba) loop over all environments, with per-environment horizons
and uncapped lifetimes. Tests hold both bit-identical to Gymnasium's own classes.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv as GymCartPoleEnv
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv as GymCartPoleVectorEnv
from gymnasium.vector import AutoresetMode

from timegen import ends
from timegen.envs import CARTPOLE
from timegen.envs.compiled import count_step, is_truncated, reset_all, reset_counts
from timegen.horizon import (
    DEFAULT_MAX_LIFETIME,
    HorizonArg,
    check_horizon,
    check_max_lifetime,
    per_env_horizons,
    step_limits,
)
from timegen.recording import LifetimeCounters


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
    training horizon, or at ``max_lifetime`` when uncapped (see ``timegen.horizon``). The
    record's ``end`` says which: ``pole_angle`` (named first when both hold) or
    ``cart_position`` (:func:`end_cause`), ``horizon`` or ``max_lifetime``.

    ## Arguments
    ``horizon`` (default 500), ``max_lifetime`` (default 10,000,000), ``training_horizon``
    and ``sutton_barto_reward`` (Gymnasium's option), passed through ``gym.make``.

    ## Version History
    - v1: Gymnasium CartPole-v1 physics; timegen horizon semantics.
    """


_NO_FRESH_STATES = np.zeros((4, 0))

# Gymnasium CartPole constants (gymnasium.envs.classic_control.cartpole).
GRAVITY, MASSCART, MASSPOLE, LENGTH, FORCE_MAG, TAU = 9.8, 1.0, 0.1, 0.5, 10.0, 0.02
TOTAL_MASS = MASSPOLE + MASSCART
POLEMASS_LENGTH = MASSPOLE * LENGTH
_GYMNASIUM = GymCartPoleEnv()
THETA_THRESHOLD = _GYMNASIUM.theta_threshold_radians
"""Gymnasium's termination threshold of the pole angle, 12 degrees in radians."""
X_THRESHOLD = _GYMNASIUM.x_threshold
"""Gymnasium's termination threshold of the cart position, 2.4."""
del _GYMNASIUM

POLE_ANGLE, CART_POSITION = CARTPOLE.end_causes
"""Why a CartPole lifetime can terminate (the task table's ``end_causes``): the pole fell
(|theta| > :data:`THETA_THRESHOLD`), the cart left the track (|x| > :data:`X_THRESHOLD`)."""


def end_causes_of_states(state: np.ndarray, x_threshold: float = X_THRESHOLD,
                         theta_threshold: float = THETA_THRESHOLD) -> np.ndarray:  # fmt: skip
    """Why each terminal CartPole state ended its lifetime: ``state (4, N)`` float64, one
    column ``(x, x_dot, theta, theta_dot)`` per lifetime, after its terminating step.

    Gymnasium's own tests on the float64 state: :data:`POLE_ANGLE` when the angle is beyond
    ``theta_threshold``, also when the cart is off the track on the same step (the pole is
    named first); else :data:`CART_POSITION` when the position is beyond ``x_threshold``;
    ``""`` for a state that did not terminate. Returns an object array of str, ``(N,)``.
    """
    x, theta = np.asarray(state, dtype=np.float64)[[0, 2]]
    pairs = zip(x.tolist(), theta.tolist(), strict=True)
    return np.array([_cause(a, b, x_threshold, theta_threshold) for a, b in pairs], dtype=object)


def _cause(x: float, theta: float, x_threshold: float, theta_threshold: float) -> str:
    """:func:`end_causes_of_states` of one state (plain floats: it runs at every lifetime's
    end in the scalar recorder, where numpy's per-call cost is a CartPole episode's)."""
    if theta < -theta_threshold or theta > theta_threshold:
        return POLE_ANGLE
    if x < -x_threshold or x > x_threshold:
        return CART_POSITION
    return ""


def end_cause(env: GymCartPoleEnv) -> str:
    """The task table's ``end_cause`` of CartPole: why the lifetime that the (unwrapped)
    ``env`` has just terminated ended, from its state and its own thresholds."""
    x, _, theta, _ = (float(v) for v in env.state)
    return _cause(x, theta, env.x_threshold, env.theta_threshold_radians)


@numba.njit(cache=True)
def cartpole_step(state, i, action):  # fmt: skip
    """Gymnasium ``CartPoleEnv.step`` (Euler) on column ``i`` of ``state (4, N)`` float64,
    in Gymnasium's operation order (bit-identical); returns ``terminated``. Shared by the
    vector env and the agents' compiled kernels."""
    x, x_dot, theta, theta_dot = state[0, i], state[1, i], state[2, i], state[3, i]
    force = FORCE_MAG if action == 1 else -FORCE_MAG
    costheta = math.cos(theta)
    sintheta = math.sin(theta)
    temp = (force + POLEMASS_LENGTH * (theta_dot * theta_dot) * sintheta) / TOTAL_MASS
    thetaacc = (GRAVITY * sintheta - costheta * temp) / (
        LENGTH * (4.0 / 3.0 - MASSPOLE * (costheta * costheta) / TOTAL_MASS)
    )
    xacc = temp - POLEMASS_LENGTH * thetaacc * costheta / TOTAL_MASS
    x = x + TAU * x_dot
    x_dot = x_dot + TAU * xacc
    theta = theta + TAU * theta_dot
    theta_dot = theta_dot + TAU * thetaacc
    state[0, i], state[1, i], state[2, i], state[3, i] = x, x_dot, theta, theta_dot
    return (
        x < -X_THRESHOLD or x > X_THRESHOLD or theta < -THETA_THRESHOLD or (theta > THETA_THRESHOLD)
    )


@numba.njit(cache=True)
def _step_cartpoles(state, action, steps, limits, prev_done, fresh, sutton_barto,
                    obs, reward, terminated, truncated,
                    horizon, schedule, total, at_horizon, taken, next_sample,
                    samples):  # fmt: skip
    """One Euler step of every CartPole, in Gymnasium's operation order (bit-identical).

    Environments that ended on the previous step are reset instead to the next column of
    ``fresh`` (Gymnasium's NEXT_STEP autoreset: reward 0, not terminated, not truncated).
    Every step taken is counted in the lifetime counters (:mod:`timegen.recording`).
    """
    k = 0
    for i in range(state.shape[1]):
        if prev_done[i]:
            for j in range(4):
                state[j, i] = fresh[j, k]
            k += 1
            steps[i] = 0
            reward[i] = 0.0
            terminated[i] = False
            truncated[i] = False
            reset_counts(i, schedule, total, at_horizon, taken, next_sample)
        else:
            done = cartpole_step(state, i, action[i])
            steps[i] += 1
            terminated[i] = done
            truncated[i] = is_truncated(steps[i], limits[i])
            reward[i] = (-1.0 if done else 0.0) if sutton_barto else 1.0
            count_step(i, steps[i], reward[i], horizon, schedule, total, at_horizon, taken,
                       next_sample, samples)  # fmt: skip
        for j in range(4):
            obs[i, j] = state[j, i]


class CartPoleVectorEnv(GymCartPoleVectorEnv):
    """``num_envs`` CartPoles stepped together in compiled code, with per-environment horizons.

    Physics and random draws are those of Gymnasium's ``CartPoleVectorEnv`` (one generator
    for all environments, so the same seed and actions give the same numbers), but:

    - ``horizon`` is an int >= 1, None (uncapped), or one such value per environment;
    - an uncapped environment is truncated only at ``max_lifetime`` and reported censored;
    - step counters are int64, so lifetimes far beyond 2**31 steps are counted correctly.

    Autoreset is ``NEXT_STEP``: the step after an episode ends resets that environment and
    returns reward 0. When episodes end, ``info["timegen"]`` holds the lifetime's record,
    the one the scalar id's recorder gives (:mod:`timegen.lifetimes`: ``lifespan``,
    ``censored``, returns split at ``training_horizon`` or the env's horizon, checkpoints,
    ``end``: :func:`end_causes_of_states` of a terminated one, ``horizon`` or
    ``max_lifetime`` of a truncated one), in an object array valid where the mask
    ``info["_timegen"]`` is True.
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
        horizons = per_env_horizons(horizon, num_envs)
        self.horizons = horizons
        self.training_horizon = check_horizon(training_horizon)
        self.limits = step_limits(horizons, self.max_lifetime)
        self.truncations = np.array([ends.truncation_end(h) for h in horizons], dtype=object)
        """Each environment's ``end`` when it truncates (:func:`timegen.ends.truncation_end`)."""
        self._counts = LifetimeCounters(
            [self.training_horizon or h for h in horizons], int(self.limits.max())
        )
        super().__init__(
            num_envs=num_envs,
            max_episode_steps=1,  # unused: truncation uses self.limits
            render_mode=render_mode,
            sutton_barto_reward=sutton_barto_reward,
        )
        self.steps = np.zeros(num_envs, dtype=np.int64)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = super().reset(seed=seed, options=options)
        self.steps = np.zeros(self.num_envs, dtype=np.int64)
        reset_all(np.arange(self.num_envs), *self._counts.resetting)
        return obs, info

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        assert self.state is not None, "Call reset before using step method."
        action = np.asarray(action)
        if (
            action.shape != (self.num_envs,)
            or action.dtype.kind not in "iub"
            or (action.astype(np.int64, copy=False) & ~1).any()
        ):
            raise ValueError(
                f"action must be an int array of shape ({self.num_envs},) with values in "
                f"{{0, 1}}; got {action!r}"
            )
        prev_done = self.prev_done
        fresh = (
            self.np_random.uniform(low=self.low, high=self.high, size=(4, int(prev_done.sum())))
            if prev_done.any()
            else _NO_FRESH_STATES
        )
        obs = np.empty((self.num_envs, 4), dtype=np.float32)
        reward = np.empty(self.num_envs, dtype=np.float32)
        terminated = np.empty(self.num_envs, dtype=np.bool_)
        truncated = np.empty(self.num_envs, dtype=np.bool_)
        _step_cartpoles(
            self.state,
            action,
            self.steps,
            self.limits,
            prev_done,
            fresh,
            self._sutton_barto_reward,
            obs,
            reward,
            terminated,
            truncated,
            *self._counts.arguments,
        )
        done = terminated | truncated
        self.prev_done = done
        info: dict[str, Any] = {}
        if done.any():
            why = ends.ends_of(terminated, truncated, self._causes(terminated), self.truncations)
            info["timegen"] = self._counts.records(done, self.steps, terminated, truncated, why)
            info["_timegen"] = done.copy()
        return obs, reward, terminated, truncated, info

    def _causes(self, terminated: np.ndarray) -> np.ndarray:
        """Each environment's termination cause (:func:`end_causes_of_states`), where
        ``terminated``; ``""`` elsewhere."""
        causes = np.full(self.num_envs, "", dtype=object)
        if terminated.any():
            state = self.state[:, terminated]
            causes[terminated] = end_causes_of_states(
                state, self.x_threshold, self.theta_threshold_radians
            )
        return causes
