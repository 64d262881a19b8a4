#!/usr/bin/env bash
# PPO (MLP) and recurrent PPO (LSTM) on timegen/CartPole-v1 at every protocol horizon, seeds
# 0, 1, 2, each with the RL Baselines3 Zoo's CartPole-v1 budget and hyperparameters (1e5 steps;
# timegen.sb3.CARTPOLE_ZOO), a rule fixed before any result. Needs `pip install -e ".[sb3]"`.
# Sequential and resumable: a run whose ONNX file exists is skipped, so rerun after a stop.
# Order: PPO first, seed-major (each seed at every horizon before the next), then recurrent PPO
# the same way (a recurrent-PPO run took 466-1,781 s here, a PPO run 142-420 s).
set -uo pipefail
OUT=${OUT:-reproduction/rl/agents/rl}
TIMEGEN=${TIMEGEN:-timegen}
for algo in ppo recurrent-ppo; do
  for seed in 0 1 2; do
    for horizon in 100 200 400 800 1600 3000; do
      nice -n 10 "$TIMEGEN" train-rl --algo "$algo" --env timegen/CartPole-v1 \
        --horizon "$horizon" --seed "$seed" --timesteps 100000 --out "$OUT" --no-progress \
        || echo "FAILED: $algo h$horizon s$seed" >&2
    done
  done
done
