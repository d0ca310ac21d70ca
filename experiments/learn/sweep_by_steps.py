"""Sample efficiency of one recipe: held-out success on `cluttered` every N env steps.

    .venv/bin/python -m experiments.learn.sweep_by_steps experiments/learn/sweep/ppo_C.toml \\
        --steps 300000 --every 32768

Prints one line per evaluation: config, env steps, training seconds (evaluations excluded),
held-out success and collision rate (the benchmark's held-out set: 100 episodes, seed 20260,
500-step limit). results/ppo_sweep_by_steps.csv holds the sweep of experiments/learn/sweep/.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from lab.algos import make_agent
from lab.server.bench_learn import (
    HELDOUT_EPISODES,
    HELDOUT_MAX_STEPS,
    HELDOUT_SEED,
    heldout_worlds,
    learner_config,
)
from lab.server.config import ExperimentConfig
from lab.server.evaluate import evaluate
from lab.server.warm_start import warm_start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiment", help="experiment TOML (its world is replaced)")
    parser.add_argument("--world", default="cluttered")
    parser.add_argument("--steps", type=int, default=300_000)
    parser.add_argument("--every", type=int, default=32_768)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--init-from", help="start from this policy (train.init_from)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = learner_config(f"lab:{args.experiment}", args.world, args.init_from)
    if args.init_from:  # the source's network, the experiment's other algorithm settings
        own = ExperimentConfig.from_toml(args.experiment).algo.hparams
        cfg = cfg.with_overrides({f"algo.{k}": v for k, v in own.items() if k != "hidden"})
    envs = cfg.make_train_envs(cfg.train.num_envs, args.seed)
    agent = make_agent(cfg.algo.name, envs.single_observation_space, envs.single_action_space,
                       num_envs=cfg.train.num_envs, seed=args.seed, **cfg.algo.hparams)  # fmt: skip
    if args.init_from:
        warm_start(agent, cfg, "runs")
    heldout = cfg.with_overrides({"env.max_episode_steps": HELDOUT_MAX_STEPS})
    worlds = heldout_worlds(args.world)
    trained_s = 0.0
    for target in range(args.every, args.steps + 1, args.every):
        t0 = time.perf_counter()
        agent.learn(envs, target)
        trained_s += time.perf_counter() - t0
        r = evaluate(agent.policy(), worlds, episodes=HELDOUT_EPISODES, seed=HELDOUT_SEED,
                     config=heldout)  # fmt: skip
        print(Path(args.experiment).stem, agent.num_steps, round(trained_s, 1), r.success_rate,
              r.collision_rate, flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
