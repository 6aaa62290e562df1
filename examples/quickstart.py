"""The README's quickstart, as a script: learn χ (Mountain Car → Pole Swing-Up), save and
load it, run TrLSPI from π*_s samples, and evaluate. About 30 s on 2 cores.

Run: ``python examples/quickstart.py`` (writes ``mc_to_psu.npz`` in the working directory).
"""

import gymnasium as gym

import gym_transfer  # noqa: F401  (registers the environments)
from gym_transfer import InterTaskMapping, SarsaLambda, TrLSPI, collect_transitions, evaluate

source = gym.make("gym_transfer/MountainCar-v0")
target = gym.make("PoleSwingUp-v0")

# χ from random samples of both tasks (the paper's sizes: 5,000 and 2,000)
mapping = InterTaskMapping(random_state=0, verbose=0).fit(
    collect_transitions(source, 5000, seed=0),
    collect_transitions(target, 2000, seed=0, states="uniform"),
)
mapping.save("mc_to_psu")                       # mc_to_psu.npz: arrays + JSON metadata, no pickle
mapping = InterTaskMapping.load("mc_to_psu.npz")

# TrLSPI as the paper: source samples from a near-optimal source policy π*_s
pi_s = SarsaLambda(source, random_state=0).learn(total_episodes=300)
agent = TrLSPI(target, mapping, source_samples=collect_transitions(source, 2000, policy=pi_s, seed=1),
               n_transfer=2000, random_state=0).learn()
print(agent.diagnostics_)                       # spread, distinct samples, action balance
obs, _ = target.reset(seed=0)
action, _ = agent.predict(obs, deterministic=True)
print(evaluate(agent, target, n_episodes=10, seed=0).mean_length)   # control steps
