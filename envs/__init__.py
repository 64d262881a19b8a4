"""timegen's task table: one :class:`~timegen.tasks.Task` per ``timegen/`` benchmark id.

This is the one place a task's facts live (kind, entry points, fitness key, default horizon,
scoring protocol, observation scale; for a suite task its base and perturbation). The core
registers :data:`TASKS` through the ``timegen.tasks`` entry point (``pyproject.toml``), so
adding an id is one entry here plus its module.

Every id takes ``horizon`` (int >= 1, or None for uncapped), ``max_lifetime`` (the cap on
an uncapped lifetime), ``training_horizon`` (where the recorded return is split into within
/ beyond the horizon; defaults to ``horizon``) and ``perturbation`` (a mid-life change of
the world, :mod:`timegen.perturbations`). The horizon is applied by timegen's wrappers, so
``spec.max_episode_steps`` is None and ``gym.make`` adds no ``TimeLimit``.

**Protocol numbers** (scored under :data:`timegen.protocol.VERSION`): the paper trains
CartPole at H = 100 ... 3000 and Ant at 250, 500, 1000. The paper evaluated CartPole up to
10,000,000 steps; the protocol caps a scored lifetime at 1,000,000 (20,000 simulated
seconds, 333 times the longest horizon) so a leaderboard rebuild stays within minutes on two
cores; ``timegen reproduce`` runs the paper's 10M. Reward tasks are evaluated for 10·H_max
steps so retention up to k = 10 is defined.

**The perturbation suite** (an extension beyond the paper, scored under
:data:`timegen.protocol.PERTURBATION_VERSION`): each suite task uses its base task's
horizons (so the same checkpoints are scored) and changes the world at 2·H. Lifespan tasks
run to 50,000 steps (CartPole, pendulums; >= 14·H_max after the change) or 10,000 (Hopper);
Ant to 10,000 (the recovery window [2H, 3H] and 7·H_max of search for the time to recover).

**Termination causes** (``end_causes``, the ``end`` of a terminated lifetime): CartPole ends
by ``pole_angle`` or ``cart_position`` (Gymnasium's thresholds; the pole is named when both
hold, :func:`timegen.envs.cartpole.end_causes_of_states`); the MuJoCo tasks by
``unhealthy``; the mazes never terminate. A suite task has its base task's causes.
"""

from __future__ import annotations

# importing the effect modules registers their perturbation kinds (timegen.perturbations.KINDS)
from timegen.envs import cartpole_effects, mujoco_effects  # noqa: F401
from timegen.tasks import Task

_MUJOCO = ("mujoco",)
_ROBOTICS = ("mujoco", "gymnasium_robotics")
_UNHEALTHY = ("unhealthy",)
"""Gymnasium's MuJoCo v5 tasks terminate one way, when "unhealthy" (its word): Ant and
Hopper by their ``is_healthy`` (torso height, angle, state range, finiteness), the pendulums
by the pole angle (or a non-finite state) and the tip height."""

CARTPOLE = Task(
    "timegen/CartPole-v1", "lifespan", 500, "timegen.envs.factories:make_cartpole",
    horizons=(100, 200, 400, 800, 1600, 3000), episodes=5, max_lifetime=1_000_000,
    vector_entry_point="timegen.envs.cartpole:CartPoleVectorEnv",
    summary="Gymnasium CartPole-v1 physics; the paper's balancing task",
    # the termination thresholds of position and angle; velocities rarely exceed 2
    observation_scale=(2.4, 2.0, 0.21, 2.0),
    end_causes=("pole_angle", "cart_position"), end_cause="timegen.envs.cartpole:end_cause",
    replay_entry_point="timegen.envs.cartpole_replay:CartPoleReplay",
)  # fmt: skip
ANT = Task(
    "timegen/Ant-v5", "reward", 1000, "timegen.envs.mujoco:make_ant",
    horizons=(250, 500, 1000), episodes=2, max_lifetime=10_000,
    vector_entry_point="timegen.envs.mujoco:AntVectorEnv", fitness_key="reward_forward",
    requires=_MUJOCO, end_causes=_UNHEALTHY,
    summary="Gymnasium MuJoCo Ant-v5; the paper's quadruped (forward progress)",
)  # fmt: skip
INVERTED_PENDULUM = Task(
    "timegen/InvertedPendulum-v5", "lifespan", 1000,
    "timegen.envs.mujoco:make_inverted_pendulum",
    horizons=(100, 200, 400, 800), episodes=5, max_lifetime=100_000, requires=_MUJOCO,
    end_causes=_UNHEALTHY,
    summary="Gymnasium MuJoCo InvertedPendulum-v5; fails when the pole falls",
)  # fmt: skip
INVERTED_DOUBLE_PENDULUM = Task(
    "timegen/InvertedDoublePendulum-v5", "lifespan", 1000,
    "timegen.envs.mujoco:make_inverted_double_pendulum",
    horizons=(100, 200, 400, 800), episodes=5, max_lifetime=100_000, requires=_MUJOCO,
    end_causes=_UNHEALTHY,
    summary="Gymnasium MuJoCo InvertedDoublePendulum-v5; fails when the tip drops",
)  # fmt: skip
HOPPER = Task(
    "timegen/Hopper-v5", "lifespan", 1000, "timegen.envs.mujoco:make_hopper",
    horizons=(250, 500, 1000), episodes=3, max_lifetime=10_000, requires=_MUJOCO,
    end_causes=_UNHEALTHY,
    summary="Gymnasium MuJoCo Hopper-v5; fails when the hopper falls",
)  # fmt: skip
POINT_MAZE = Task(
    "timegen/PointMaze_UMaze-v3", "reward", 300, "timegen.envs.robotics:make_point_maze",
    horizons=(300,), episodes=3, max_lifetime=3_000, extra="robotics", requires=_ROBOTICS,
    summary="gymnasium-robotics PointMaze UMaze, continuing goals",
)  # fmt: skip
ANT_MAZE = Task(
    "timegen/AntMaze_UMaze-v5", "reward", 700, "timegen.envs.robotics:make_ant_maze",
    horizons=(700,), episodes=2, max_lifetime=7_000, extra="robotics", requires=_ROBOTICS,
    summary="gymnasium-robotics AntMaze UMaze, continuing goals",
)  # fmt: skip

SUITE: tuple[Task, ...] = (
    CARTPOLE.perturbed("timegen/CartPole-LongPole-v1", "pole_length:scale=2@2H",
                       "CartPole; the pole doubles in length at 2·H", 5, 50_000),
    CARTPOLE.perturbed("timegen/CartPole-HeavyPole-v1", "pole_mass:scale=5@2H",
                       "CartPole; the pole becomes 5x heavier at 2·H", 5, 50_000),
    CARTPOLE.perturbed("timegen/CartPole-WeakPush-v1", "force_mag:scale=0.5@2H",
                       "CartPole; the push force halves at 2·H", 5, 50_000),
    CARTPOLE.perturbed("timegen/CartPole-SensorNoise-v1", "sensor_noise:seed=0,sigma=0.05@2H",
                       "CartPole; Gaussian sensor noise (sigma 0.05) from 2·H", 5, 50_000),
    CARTPOLE.perturbed("timegen/CartPole-SensorBias-v1", "sensor_bias:index=2,value=0.05@2H",
                       "CartPole; the pole-angle sensor reads 0.05 rad too high from 2·H",
                       5, 50_000),
    ANT.perturbed("timegen/Ant-LegDisabled-v5", "leg_disabled:leg=1@2H",
                  "Ant; front-left leg (1) disabled at 2·H", 2, 10_000),
    ANT.perturbed("timegen/Ant-LegShortened-v5", "leg_shortened:leg=1,scale=0.5@2H",
                  "Ant; front-left lower leg (1) halved at 2·H", 2, 10_000),
    INVERTED_PENDULUM.perturbed("timegen/InvertedPendulum-WeakMotor-v5",
                                "actuator_gain:scale=0.5@2H",
                                "InvertedPendulum; motor gain halves at 2·H", 5, 50_000),
    INVERTED_DOUBLE_PENDULUM.perturbed("timegen/InvertedDoublePendulum-WeakMotor-v5",
                                       "actuator_gain:scale=0.5@2H",
                                       "InvertedDoublePendulum; motor gain halves at 2·H",
                                       5, 50_000),
    HOPPER.perturbed("timegen/Hopper-HeavyTorso-v5", "body_mass:body=torso,scale=1.5@2H",
                     "Hopper; torso mass and inertia x1.5 at 2·H", 3, 10_000),
)  # fmt: skip
"""The perturbation suite: every perturbation applied at 2·H, beyond the training horizon."""

TASKS: tuple[Task, ...] = (
    CARTPOLE, ANT, INVERTED_PENDULUM, INVERTED_DOUBLE_PENDULUM, HOPPER, POINT_MAZE, ANT_MAZE,
    *SUITE,
)  # fmt: skip
"""Every timegen id, a suite task after its base (the order of ``timegen envs``)."""

__all__ = ["SUITE", "TASKS"]
