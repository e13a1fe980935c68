"""Train a Stable-Baselines3 agent on a gear_env environment, evaluate it, save it.

CleanRL-style: every setting is a field of ``Args`` (each a command-line flag); the seed goes
to the env and the agent in one place; SB3 writes TensorBoard logs; the model, its config and
the evaluation (accuracy of the final decisions, mean reward, mean number of measurement
windows used) are saved to ``--out``.

    python agents/train_sb3.py --env GearDiagnosis-v0 --observation spectrum --dataset results/benchmark/data
    python agents/train_sb3.py --env GearActiveDiagnosis-v0 --observation spectrum --algo dqn --window-s 0.1
    python agents/train_sb3.py --env GearActiveDiagnosis-v0 --algo recurrent_ppo --observation posterior \
        --classifier results/active/classifier --dataset results/active/episodes --max-windows 8
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym

import gear_env  # noqa: F401 - registers the envs
from gear_env.learn.args import parse_args, run_script
from gear_env.learn.rl import evaluate_agent, make_agent


@dataclass
class Args:
    env: str = "GearDiagnosis-v0"
    """GearDiagnosis-v0 or GearActiveDiagnosis-v0"""
    algo: str = "ppo"
    """ppo, dqn or recurrent_ppo (sb3-contrib's RecurrentPPO, an LSTM policy)"""
    observation: str = "spectrum"
    """the observation kind: swvd, stft, spectrum, envelope, order, order_swvd, indicators; posterior (active env)"""
    classifier: str = ""
    """GearActiveDiagnosis-v0 with --observation posterior: the per-window model folder (its windows' length)"""
    dataset: str = ""
    """replay episodes from this dataset (train split) instead of simulating"""
    eval_split: str = "test"
    """with --dataset: the split the agent is evaluated on"""
    window_s: float = 0.25
    """window length [s] (with --classifier: the classifier's)"""
    max_windows: int = 3
    """GearActiveDiagnosis-v0: the budget"""
    timesteps: int = 4096
    """environment steps to train for"""
    eval_episodes: str = "200"
    """episodes of the final evaluation, drawn at random; all (with --dataset): every stored episode of --eval-split
    once, in order, as the benchmarks score their agents"""
    seed: int = 0
    """seeds the env and the agent"""
    out: str = ""
    """folder for the model, its config and the evaluation; '' means results/agents/ENV-ALGO-OBSERVATION"""


def make_env(args: Args, split: str | None = None) -> gym.Env:
    if args.classifier and args.env != "GearActiveDiagnosis-v0":
        raise ValueError(f"--classifier applies to GearActiveDiagnosis-v0 (observation posterior), not {args.env}")
    kwargs: dict = {"observation": args.observation}
    if args.dataset:
        kwargs |= {"dataset": args.dataset, "split": split or "train"}
    if args.env == "GearActiveDiagnosis-v0":
        kwargs["max_windows"] = args.max_windows
        if args.classifier:
            kwargs["classifier"] = args.classifier
    if not args.classifier and (args.env == "GearActiveDiagnosis-v0" or not args.dataset):
        kwargs["sampler"] = {"duration_s": args.window_s}
    return gym.make(f"gear_env:{args.env}", **kwargs)


def eval_episodes(args: Args) -> int | str:
    """``--eval-episodes`` as ``evaluate_agent`` takes it, refused before any training if it cannot be met."""
    if args.eval_episodes == "all":
        if not args.dataset:
            raise ValueError("--eval-episodes all scores every stored episode of --eval-split: give --dataset too")
        return "all"
    try:
        episodes = int(args.eval_episodes)
    except ValueError:
        episodes = 0
    if episodes < 1:
        raise ValueError(f"--eval-episodes = {args.eval_episodes!r} must be an int >= 1 or 'all'")
    return episodes


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(Args, argv, __doc__)
    episodes = eval_episodes(args)
    env = make_env(args)
    evaluation_env = make_env(args, args.eval_split)  # made before training, so a bad --eval-split is refused at once
    out = Path(args.out or f"results/agents/{args.env}-{args.algo}-{args.observation}")
    model = make_agent(env, args.algo, args.seed, tensorboard_log=str(out / "tensorboard"))
    model.learn(total_timesteps=args.timesteps)
    result = {"args": dataclasses.asdict(args),
              "evaluation": evaluate_agent(model, evaluation_env, episodes, args.seed + 1)}
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "model.zip")
    (out / "result.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result["evaluation"]))
    return result


if __name__ == "__main__":
    run_script(main)
