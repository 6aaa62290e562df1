"""DQN on PoleSwingUp-v0 with and without a replay buffer prefilled with transferred samples.

Every arm runs the same DQN (rl-baselines3-zoo's CartPole-v1 hyperparameters, not tuned
here) for the same number of environment steps; only the buffer's starting content
differs:

* ``dqn``        — nothing prefilled (the zoo's ``learning_starts=1000``);
* ``transfer``   — prefilled with samples transferred from Mountain Car by χ
  (``learning_starts=0``: SB3 counts env steps, not buffer size);
* ``pool``       — prefilled with χ's target pool itself, the real random-policy target
  samples χ was fitted on (``learning_starts=0``): the control that tells whether χ's
  choice of samples beats simply reusing the target data the mapping needed;
* ``keep-apart`` — (optional) the transferred samples in a :class:`TransferReplayBuffer`
  that mixes ``--transfer-fraction`` of them into every batch for the whole run.

Measured, per seed: the greedy policy's control steps (episode length, capped at 3000,
the mean over ``--eval-episodes`` start states) every ``--eval-freq`` env steps, and the
first evaluation at which the mean reaches 500. χ is fitted once (or loaded with
``--mapping``); each seed transfers anew with its own ``random_state``.

    nice -n 10 python benchmarks/bench_sb3_dqn.py                 # 20,000 steps, 5 seeds
    python benchmarks/bench_sb3_dqn.py --timesteps 2000 --seeds 1 --eval-freq 1000   # a smoke run

``--resume`` keeps finished (arm, seed) runs with the same settings and runs the rest, so
arms can be run at different times (``--arms dqn`` first, ``--arms transfer,pool --resume`` later).

Writes ``results/sb3_dqn.md`` (the table, also printed), ``results/sb3_dqn.csv`` (one row
per arm and seed) and ``results/sb3_dqn_curves.csv`` (every evaluation).
"""

from __future__ import annotations

import argparse
import csv
import importlib
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback

import gym_transfer
from gym_transfer import Transitions, collect_transitions
from gym_transfer.agents import transfer_diagnostics
from gym_transfer.benchmark.dqn import DQN_DEFAULTS
from gym_transfer.sb3 import TransferReplayBuffer, prefill_replay_buffer

CAP = 3000  # control-step cap (PoleSwingUp-v0's max_episode_steps)
THRESHOLD = 500  # control steps to reach

# rl-baselines3-zoo hyperparams/dqn.yml, CartPole-v1 (the closest published setting): the
# benchmark's DQN settings with the zoo's own [256, 256] network.
ZOO_DQN: dict[str, Any] = dict(DQN_DEFAULTS, policy_kwargs={"net_arch": [256, 256]})


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--timesteps", type=int, default=20_000)
    p.add_argument("--seeds", type=int, default=5, help="number of seeds (0, 1, ...)")
    p.add_argument("--arms", default="dqn,transfer,pool", help="comma-separated: dqn, transfer, pool, keep-apart")
    p.add_argument("--eval-freq", type=int, default=1000, help="env steps between evaluations")
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--mapping", help="load a saved InterTaskMapping instead of fitting one")
    p.add_argument("--n-source", type=int, default=5000, help="random Mountain Car samples to fit χ on")
    p.add_argument("--n-target", type=int, default=2000, help="random Pole Swing-Up samples to fit χ on")
    p.add_argument("--n-transfer", type=int, default=5000, help="source samples transferred per seed")
    p.add_argument("--sarsa-episodes", type=int, default=300, help="SARSA(λ) episodes for π*_s")
    p.add_argument("--transfer-fraction", type=float, default=0.25, help="keep-apart arm's batch share")
    p.add_argument("--out", default="results", help="output folder")
    p.add_argument("--resume", action="store_true",
                   help="keep the (arm, seed) rows already in OUT/sb3_dqn.csv with the same settings; run the rest")
    return p.parse_args(argv)


# ------------------------------------------------------------------ evaluation
def greedy_lengths(model: DQN, env: gym.Env, n: int, seed: int) -> np.ndarray:
    """Control steps of ``n`` greedy episodes (``gym_transfer.evaluate``: lockstep through
    the env's vectorised ``dynamics``, capped at the env's 3000-step limit)."""
    return np.asarray(gym_transfer.evaluate(model, env, n_episodes=n, seed=seed).lengths)


class ControlStepsCallback(BaseCallback):
    """Evaluate the greedy policy every ``eval_freq`` env steps (single env)."""

    def __init__(self, env: gym.Env, eval_freq: int, n_episodes: int, seed: int) -> None:
        super().__init__()
        self.env, self.eval_freq, self.n_episodes, self.seed = env, eval_freq, n_episodes, seed
        self.curve: list[tuple[int, float]] = []

    def _on_step(self) -> bool:
        if self.num_timesteps % self.eval_freq == 0:
            lengths = greedy_lengths(self.model, self.env, self.n_episodes, self.seed)  # type: ignore[arg-type]
            self.curve.append((self.num_timesteps, float(lengths.mean())))
        return True


# ------------------------------------------------------------------ samples
def fit_mapping(args: argparse.Namespace, source: gym.Env, target: gym.Env) -> Any:
    if args.mapping:
        return gym_transfer.InterTaskMapping.load(args.mapping)
    return gym_transfer.InterTaskMapping(random_state=0, verbose=0).fit(
        collect_transitions(source, args.n_source, seed=0),
        collect_transitions(target, args.n_target, seed=0),
    )


def source_policy(args: argparse.Namespace, source: gym.Env) -> Any | None:
    """SARSA(λ)'s greedy policy on Mountain Car (TrLSPI's π*_s), if the agents offer it."""
    agents = importlib.import_module("gym_transfer.agents")
    if not hasattr(agents, "SarsaLambda"):
        return None
    return agents.SarsaLambda(source, random_state=0).learn(total_episodes=args.sarsa_episodes)


def diagnostics(t: Transitions) -> str:
    d = transfer_diagnostics(t)
    return (f"{d['n']} samples, {d['n_distinct']} distinct, action shares "
            f"{[round(f, 2) for f in d['action_fractions']]}, state std {[round(x, 3) for x in d['obs_std']]}")


# ------------------------------------------------------------------ one run
def run(arm: str, seed: int, samples: Transitions | None, args: argparse.Namespace) -> dict[str, Any]:
    env = gym.make("PoleSwingUp-v0")
    eval_env = gym.make("PoleSwingUp-v0")
    kw = dict(ZOO_DQN, policy_kwargs=dict(ZOO_DQN["policy_kwargs"]))
    if arm != "dqn":
        kw["learning_starts"] = 0
    if arm == "keep-apart":
        kw["replay_buffer_class"] = TransferReplayBuffer
        kw["replay_buffer_kwargs"] = {"transfer_fraction": args.transfer_fraction, "random_state": seed}
    model = DQN("MlpPolicy", env, seed=seed, device="cpu", **kw)
    n_prefilled = prefill_replay_buffer(model, samples) if samples is not None else 0
    callback = ControlStepsCallback(eval_env, args.eval_freq, args.eval_episodes, seed=100_000 + 1000 * seed)
    t0 = time.perf_counter()
    model.learn(args.timesteps, callback=callback)
    seconds = time.perf_counter() - t0
    final = float(greedy_lengths(model, eval_env, 2 * args.eval_episodes, seed=200_000 + 1000 * seed).mean())
    reached = [step for step, mean in callback.curve if mean >= THRESHOLD]
    return {
        "arm": arm,
        "seed": seed,
        "prefilled": n_prefilled,
        "final_control_steps": final,
        "best_eval_control_steps": max((m for _, m in callback.curve), default=float("nan")),
        "steps_to_500": reached[0] if reached else None,
        "train_seconds": round(seconds, 1),
        "curve": callback.curve,
    }


# ------------------------------------------------------------------ report
def table(rows: list[dict[str, Any]], args: argparse.Namespace, notes: list[str]) -> str:
    lines = [
        f"# DQN on PoleSwingUp-v0, {args.timesteps:,} env steps, {len({r['seed'] for r in rows})} seeds",
        "",
        "| arm | prefilled | final control steps, mean ± sd | median | best eval (mean) | reached 500 | env steps to 500 (median of those reaching) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for arm in dict.fromkeys(r["arm"] for r in rows):
        rs = [r for r in rows if r["arm"] == arm]
        final = np.array([r["final_control_steps"] for r in rs])
        best = np.array([r["best_eval_control_steps"] for r in rs])
        hits = [r["steps_to_500"] for r in rs if r["steps_to_500"] is not None]
        to500 = f"{int(np.median(hits)):,}" if hits else "—"
        lines.append(
            f"| {arm} | {rs[0]['prefilled']:,} | {final.mean():.0f} ± {final.std():.0f} | {np.median(final):.0f} "
            f"| {best.mean():.0f} | {len(hits)}/{len(rs)} | {to500} |"
        )
    lines += [
        "",
        f"Control steps: greedy episode length (cap {CAP}); final = mean over {2 * args.eval_episodes} start "
        f"states after training, per seed, then over seeds; evaluations of {args.eval_episodes} episodes "
        f"every {args.eval_freq:,} env steps give 'best eval' and 'env steps to 500' (first evaluation "
        f"with mean >= {THRESHOLD}). DQN: rl-zoo CartPole-v1 hyperparameters; learning_starts=1000 for "
        "`dqn`, 0 for the prefilled arms.",
        "",
        *notes,
    ]
    return "\n".join(lines) + "\n"


FIELDS = ["arm", "seed", "prefilled", "final_control_steps", "best_eval_control_steps", "steps_to_500",
          "train_seconds", "timesteps", "eval_freq", "eval_episodes"]


def load_rows(out: Path, args: argparse.Namespace) -> tuple[list[dict[str, Any]], list[str]]:
    """Rows of an earlier run with the same settings (``--resume``), with their curves."""
    if not (out / "sb3_dqn.csv").exists():
        return [], []
    curves: dict[tuple[str, int], list[tuple[int, float]]] = {}
    if (out / "sb3_dqn_curves.csv").exists():
        with open(out / "sb3_dqn_curves.csv", newline="") as fh:
            for c in csv.DictReader(fh):
                curves.setdefault((c["arm"], int(c["seed"])), []).append((int(c["env_steps"]), float(c["mean_control_steps"])))
    rows = []
    with open(out / "sb3_dqn.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            same = (int(r["timesteps"]), int(r["eval_freq"]), int(r["eval_episodes"])) == (
                args.timesteps, args.eval_freq, args.eval_episodes)
            if same:
                rows.append({
                    **r, "seed": int(r["seed"]), "prefilled": int(r["prefilled"]),
                    "final_control_steps": float(r["final_control_steps"]),
                    "best_eval_control_steps": float(r["best_eval_control_steps"]),
                    "steps_to_500": int(r["steps_to_500"]) if r["steps_to_500"] else None,
                    "curve": curves.get((r["arm"], int(r["seed"])), []),
                })
    notes_file = out / "sb3_dqn_notes.json"
    notes = json.loads(notes_file.read_text()) if notes_file.exists() else []
    return rows, notes


def save(out: Path, rows: list[dict[str, Any]], notes: list[str], args: argparse.Namespace) -> str:
    out.mkdir(parents=True, exist_ok=True)
    order = {"dqn": 0, "transfer": 1, "pool": 2, "keep-apart": 3}
    rows = sorted(rows, key=lambda r: (order[r["arm"]], r["seed"]))
    text = table(rows, args, notes)
    (out / "sb3_dqn.md").write_text(text)
    (out / "sb3_dqn_notes.json").write_text(json.dumps(notes, indent=1, ensure_ascii=False))
    with open(out / "sb3_dqn.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    with open(out / "sb3_dqn_curves.csv", "w", newline="") as fh:
        w2 = csv.writer(fh)
        w2.writerow(["arm", "seed", "env_steps", "mean_control_steps"])
        for r in rows:
            for step, mean in r["curve"]:
                w2.writerow([r["arm"], r["seed"], step, f"{mean:.1f}"])
    return text


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    torch.set_num_threads(1)
    arms = [a.strip() for a in args.arms.split(",") if a.strip()]
    unknown = set(arms) - {"dqn", "transfer", "pool", "keep-apart"}
    if unknown:
        raise SystemExit(f"unknown arms {sorted(unknown)}")
    out = Path(args.out)
    rows, notes = load_rows(out, args) if args.resume else ([], [])
    done = {(r["arm"], r["seed"]) for r in rows}
    todo = [(seed, arm) for seed in range(args.seeds) for arm in arms if (arm, seed) not in done]
    source = gym.make("gym_transfer/MountainCar-v0")
    target = gym.make("PoleSwingUp-v0")

    def note(text: str) -> None:
        if text not in notes:
            notes.append(text)

    mapping = policy = None
    if {arm for _, arm in todo} - {"dqn"}:
        t0 = time.perf_counter()
        mapping = fit_mapping(args, source, target)
        how = f"loaded from {args.mapping}" if args.mapping else (
            f"fitted on {args.n_source} random source / {args.n_target} random target samples (random_state=0)")
        note(f"χ: {how} in {time.perf_counter() - t0:.0f} s; its target pool: {diagnostics(mapping.target_)}.")
        policy = source_policy(args, source)
        note(f"Source samples: {args.n_transfer} per seed from " + (
            f"SARSA(λ)'s greedy policy ({args.sarsa_episodes} episodes)." if policy is not None
            else "the mapping's random source samples (gym_transfer.agents.SarsaLambda not available)."))

    transferred: dict[int, Transitions] = {}
    for seed, arm in todo:
        samples = None
        if arm in ("transfer", "keep-apart"):
            assert mapping is not None
            if seed not in transferred:
                src = (collect_transitions(source, args.n_transfer, policy=policy, seed=seed) if policy is not None
                       else mapping.source_[: args.n_transfer])
                transferred[seed] = mapping.transfer(src, random_state=seed)
                note(f"Seed {seed} transferred: {diagnostics(transferred[seed])}.")
            samples = transferred[seed]
        elif arm == "pool":
            assert mapping is not None
            samples = mapping.target_
        row = run(arm, seed, samples, args)
        row.update(timesteps=args.timesteps, eval_freq=args.eval_freq, eval_episodes=args.eval_episodes)
        print(f"{arm:>10} seed {seed}: final {row['final_control_steps']:.0f}, "
              f"to 500: {row['steps_to_500']}, {row['train_seconds']} s", flush=True)
        rows.append(row)
        save(out, rows, notes, args)  # after every run, so an interrupted benchmark keeps its results

    print(save(out, rows, notes, args))
    print(f"wrote {out / 'sb3_dqn.md'}, {out / 'sb3_dqn.csv'}, {out / 'sb3_dqn_curves.csv'}")


if __name__ == "__main__":
    main()
