"""Why the dynamics learner misses Taylor et al.'s mapping on (d) MountainCar → MountainCar3D.

Two measurements, both cheap (about a minute on one core):

1. **The forward model f̂_t**, fit as ``DynamicsConsistentMapping`` fits it (on the pair's
   2,000 standardised target samples), scored on 4,000 held-out target transitions: R² of
   the predicted state change per state dimension, on all of them and on the *smooth* ones
   (no wall hit, no clipped speed: the step is a smooth function of the state there). One
   row per forward-model option: the default cubic least squares, Huber's loss, trimming of
   non-smooth transitions (``step_inliers``), and random Fourier features with either loss.
2. **Which maps the dynamics prefer**: ``assess``'s dynamics score (under the 3-D car's true
   dynamics) and R² against Taylor's mapping, for Taylor's mapping and for the maps that
   send the source onto one axis and hold the other axis at rest on the valley floor.

    .venv/bin/python benchmarks/bench_forward_model.py            # writes results/mapping/forward_model.md

Seeds 0–9 (the pair's collection seeds of ``bench_correspondence.py``).
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

import gym_transfer  # noqa: E402,F401  (registers the envs)
from gym_transfer.mapping import HandCodedMapping, assess  # noqa: E402
from gym_transfer.mapping._scaling import Standardizer  # noqa: E402
from gym_transfer.mapping.dynamics_consistent import fit_forward_model, step_inliers  # noqa: E402
from gym_transfer.pairs import get_pair  # noqa: E402

OUT = Path("results/mapping")
N_FOURIER, LENGTHSCALE = 200, 1.0  # DynamicsConsistentMapping's defaults for forward_model="fourier"
OPTIONS = {  # label -> (fourier features?, loss, trim threshold)
    "cubic, least squares (default)": (False, "squared", 0.0),
    "cubic, Huber": (False, "huber", 0.0),
    "cubic, least squares on step_inliers (5 robust σ)": (False, "squared", 5.0),
    "Fourier, least squares": (True, "squared", 0.0),
    "Fourier, Huber": (True, "huber", 0.0),
}
VALLEY = -math.pi / 6  # the valley floor of the 3-D car: cos 3u = 0, no slope force


def _smooth(next_obs: np.ndarray) -> np.ndarray:
    """MountainCar3D transitions without a wall hit or a clipped speed (x, y, ẋ, ẏ)."""
    pos, vel = next_obs[:, :2], next_obs[:, 2:]
    return ~((np.abs(pos + 1.2) < 1e-12) | (np.abs(pos - 0.6) < 1e-12) | (np.abs(np.abs(vel) - 0.07) < 1e-12)).any(1)


def forward_models(seeds: list[int]) -> tuple[dict[str, dict[str, np.ndarray]], float]:
    """Option -> {"all", "smooth"} -> R² per state dimension, shape (n_seeds, 4); the smooth fraction."""
    pair = get_pair("mc-to-mc3d")
    out: dict[str, dict[str, list[np.ndarray]]] = {k: {"all": [], "smooth": []} for k in OPTIONS}
    fractions = []
    for seed in seeds:
        _, tgt = pair.collect(seed)
        _, held = pair.collect(7_000 + seed, n_source=2, n_target=4_000)
        sc = Standardizer.fit(np.vstack([tgt.obs, tgt.next_obs]))  # as DynamicsConsistentMapping
        Z, Zn = sc.transform(tgt.obs), sc.transform(tgt.next_obs)
        H, Hn = sc.transform(held.obs), sc.transform(held.next_obs)
        sm = _smooth(held.next_obs)
        fractions.append(sm.mean())
        rng = np.random.default_rng(seed)
        omega = rng.standard_normal((4, N_FOURIER)) / LENGTHSCALE
        phase = rng.uniform(0, 2 * math.pi, N_FOURIER)
        for label, (fourier, loss, trim) in OPTIONS.items():
            keep = step_inliers(Z, tgt.actions, Zn, tgt.n_actions, trim) if trim > 0 else np.ones(len(Z), bool)
            fm = fit_forward_model(Z[keep], tgt.actions[keep], Zn[keep], tgt.n_actions, loss=loss,
                                   omega=omega if fourier else None, phase=phase if fourier else None)
            d_true, d_pred = Hn - H, fm.predict(H, held.actions) - H
            for name, m in (("all", np.ones(len(H), bool)), ("smooth", sm)):
                r2 = 1 - ((d_true[m] - d_pred[m]) ** 2).sum(0) / ((d_true[m] - d_true[m].mean(0)) ** 2).sum(0)
                out[label][name].append(r2)
    return {k: {n: np.array(v) for n, v in d.items()} for k, d in out.items()}, float(np.mean(fractions))


def preferred_maps(seeds: list[int]) -> dict[str, dict[str, np.ndarray]]:
    """Map -> {"dynamics", "r2_min"} over seeds: which maps the 3-D car's dynamics prefer."""
    pair = get_pair("mc-to-mc3d")
    src, tgt = pair.make_source(), pair.make_target()
    maps = {
        "Taylor et al. (the reference): x → x, y; ẋ → ẋ, ẏ": pair.reference_mapping(src, tgt),
        "x → x, ẋ → ẋ; y at rest on the valley floor": HandCodedMapping(
            np.array([[1.0, 0], [0, 0], [0, 1], [0, 0]]), [1, 0, 2], source=src, target=tgt,
            state_offset=[0, VALLEY, 0, 0]),
        "x → y, ẋ → ẏ; x at rest on the valley floor": HandCodedMapping(
            np.array([[0, 0], [1.0, 0], [0, 0], [0, 1]]), [3, 0, 4], source=src, target=tgt,
            state_offset=[VALLEY, 0, 0, 0]),
        "x → x, ẋ → ẋ; y at rest at the box centre (not a fixed point)": HandCodedMapping(
            np.array([[1.0, 0], [0, 0], [0, 1], [0, 0]]), [1, 0, 2], source=src, target=tgt,
            state_offset=[0, -0.3, 0, 0]),
    }
    out: dict[str, dict[str, list[float]]] = {k: {"dynamics": [], "r2_min": []} for k in maps}
    for seed in seeds:
        _, target = pair.collect(seed)
        held, _ = pair.collect(10_000 + seed, n_source=2_000, n_target=2)  # bench_correspondence's held-out set
        for label, m in maps.items():
            assert m is not None
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rep = assess(m.fit(target=target), held, target, pair=pair, env=tgt, random_state=seed)
            assert rep.r2 is not None and rep.dynamics_score is not None
            out[label]["dynamics"].append(rep.dynamics_score)
            out[label]["r2_min"].append(float(np.nanmin(rep.r2)))
    return {k: {n: np.array(v) for n, v in d.items()} for k, d in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args()
    torch.set_num_threads(1)
    seeds = list(range(args.seeds))
    t0 = time.process_time()
    fms, smooth = forward_models(seeds)
    pref = preferred_maps(seeds)
    cpu = time.process_time() - t0
    lines = ["# (d) MountainCar → MountainCar3D: the forward model and the maps the dynamics prefer "
             "(benchmarks/bench_forward_model.py)", "",
             f"Seeds {seeds[0]}–{seeds[-1]}; {cpu:.0f} CPU-s. Means over seeds [min, max].", "",
             "## 1. The forward model f̂_t on held-out target transitions", "",
             "R² of the predicted state change (standardised units) per state dimension, fit on the pair's 2,000 "
             "uniform target samples, scored on 4,000 held-out ones: all of them, and the smooth ones (no wall "
             "hit, no clipped speed; "
             f"{100 * smooth:.1f} % of them). Fourier: {N_FOURIER} features, length-scale {LENGTHSCALE} (the options' defaults).", "",
             "| forward model | R² x, y, ẋ, ẏ: all transitions | R² x, y, ẋ, ẏ: smooth transitions |",
             "| --- | --- | --- |"]

    def cells(a: np.ndarray) -> str:
        return ", ".join(f"{m:.3f}" for m in a.mean(0)) + f" (worst seed's velocity R²: {a[:, 2:].min():.3f})"

    for label, d in fms.items():
        lines.append(f"| {label} | {cells(d['all'])} | {cells(d['smooth'])} |")
    lines += ["", "## 2. Which maps the 3-D car's dynamics prefer", "",
              "`assess` on bench_correspondence's 2,000 held-out source samples of each seed: dynamics score under "
              "the true target dynamics (0 = consistent, 1 = random pairing) and min R² over the state dimensions "
              "against Taylor et al.'s mapping (best over the x ↔ y swap).", "",
              "| map | dynamics score | min R² against Taylor's |", "| --- | --- | --- |"]
    for label, d in pref.items():
        dy, r2 = d["dynamics"], d["r2_min"]
        lines.append(f"| {label} | {dy.mean():.2g} [{dy.min():.2g}, {dy.max():.2g}] | "
                     f"{r2.mean():.2f} [{r2.min():.2f}, {r2.max():.2f}] |")
    text = "\n".join(lines) + "\n"
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "forward_model.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
