"""Learned PI/PID tuning rules for FOPTD plants vs AMIGO, SIMC and a per-plant optimiser.

Trains PPO and/or SAC policies (``--algos``) on the contextual problem ``foptd-rule``
(pidgym.systems.loop.foptd_rule: observation ``[τ, log10 K]``, action the normalised PI or PID
gains (``--structure``), reward ``-log`` of the normalised load IAE with the Ms penalty), one
per algorithm and training seed, and compares them on the problem's held-out plants with

* AMIGO (Åström & Hägglund 2004) and SIMC (Skogestad 2003, ``τc = θ``; for a FOPTD model the
  SIMC PID is the PI, ``τD = τ2 = 0``) of the same structure on the true model (no fit),
* a per-plant optimiser run (PSO, Deb's rules on ``Ms <= ms_max`` and stability),

by the IAE ratio to the per-plant best feasible IAE found by any method, Ms and the fraction
of plants with a feasible design. Writes ``OUT/results.json`` and ``OUT/report.md``
(``results_<structure>_<algos>.json`` / ``report_<structure>_<algos>.md`` for any study but
PPO on PI; policies in ``OUT/policies/<algo>_s<seed>[_pid]``).

Usage::

    python scripts/learned_rules_study.py --seeds 5 --episodes 4096 --algos ppo sac \
        --structure pi --out docs/results/learned-rules
"""

from __future__ import annotations

import argparse
import json
import re
import time
from pathlib import Path

import numpy as np

from pidgym.controllers.tuning_rules import amigo, simc
from pidgym.envs.registration import register_env
from pidgym.jsonio import to_jsonable, write_json
from pidgym.optimizers import minimize
from pidgym.problems import make_problem
from pidgym.provenance import provenance
from pidgym.rl.train import TrainConfig, train

ENV_ID = "FOPTDRule-v0"
TAG = re.compile(r"^(ppo|sac)_s\d+$")


def per_plant_optimum(prob, plant, budget: int, seed: int) -> np.ndarray:
    """PSO on one plant's normalised IAE under Deb's rules (stability, Ms)."""

    def fitness(X):
        b = prob.evaluate(X, [plant] * X.shape[0], np.zeros(X.shape[0]))
        iae = np.nan_to_num(b.metrics["iae_n"], nan=1e3)
        over = np.maximum(0.0, np.nan_to_num(b.metrics["ms"], nan=1e3) - prob.ms_max)
        unstable = b.diverged.astype(float)
        return iae, np.stack([unstable, over], axis=1)

    res = minimize(fitness, prob.space, "pso", budget, seed=seed)
    return np.asarray(res.best_x, dtype=float)


def score(prob, plants, G: np.ndarray) -> dict[str, np.ndarray]:
    b = prob.evaluate(G, plants, np.zeros(len(plants)))
    return {"iae": b.metrics["iae_n"], "ms": b.metrics["ms"],
            "feasible": b.metrics["feasible"].astype(bool)}  # fmt: skip


def summarise(name: str, s: dict[str, np.ndarray], best: np.ndarray) -> dict[str, float]:
    ratio = np.where(np.isfinite(s["iae"]), s["iae"] / best, np.inf)
    feas_ratio = np.where(s["feasible"], ratio, np.inf)
    return {
        "method": name,
        "median_ratio": float(np.median(ratio)),
        "median_ratio_feasible_only": float(np.median(feas_ratio)),
        "q90_ratio": float(np.quantile(ratio, 0.9)),
        "median_ms": float(np.nanmedian(s["ms"])),
        "max_ms": float(np.nanmax(s["ms"])),
        "fraction_feasible": float(np.mean(s["feasible"])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--episodes", type=int, default=8192)
    ap.add_argument("--n-heldout", type=int, default=60)
    ap.add_argument("--opt-budget", type=int, default=1000)
    ap.add_argument("--algos", nargs="+", default=["ppo"], choices=["ppo", "sac"])
    ap.add_argument("--structure", default="pi", choices=["pi", "pid"])
    ap.add_argument("--out", type=Path, default=Path("docs/results/learned-rules"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    st = args.structure
    # the first study (PPO, PI) keeps the plain names; every other study gets a suffix
    suffix = "" if (st, args.algos) == ("pi", ["ppo"]) else f"_{st}_{'_'.join(args.algos)}"
    pol_suffix = "" if st == "pi" else f"_{st}"
    env_kwargs = {"structure": st}
    register_env(ENV_ID, "foptd-rule")
    prob = make_problem("foptd-rule", **env_kwargs)
    plants = prob.heldout_plants(args.n_heldout)
    obs = np.stack([prob.observe(p) for p in plants])

    t0 = time.perf_counter()
    learned: dict[str, np.ndarray] = {}
    train_s: dict[str, float] = {}
    for algo in args.algos:
        for seed in range(args.seeds):
            tag = f"{algo}_s{seed}"
            cfg = TrainConfig(env_id=ENV_ID, algo=algo, timesteps=args.episodes, seed=seed,
                              env_kwargs=env_kwargs)  # fmt: skip
            res = train(cfg, args.out / "policies" / f"{tag}{pol_suffix}")
            act, _ = res.model.predict(obs, deterministic=True)
            learned[tag] = prob.space.from_action(np.asarray(act, dtype=float))
            train_s[tag] = float(res.seconds)
            print(f"{tag} {st}: {res.episodes} episodes, {res.seconds:.0f} s", flush=True)
    t_train = time.perf_counter() - t0
    dim = prob.space.dim

    def rule(fn, p):
        g = fn(p)
        return p.to_normalised(np.array(g.as_tuple()[:dim]))

    rules = {
        "amigo": np.array([rule(lambda p: amigo(p.K, p.L, p.T, st), p) for p in plants]),
        "simc": np.array([rule(lambda p: simc(p.K, p.T, p.L, 0.0, None, st), p) for p in plants]),
    }
    t1 = time.perf_counter()
    opt = np.array([per_plant_optimum(prob, p, args.opt_budget, i) for i, p in enumerate(plants)])
    t_opt = time.perf_counter() - t1

    scores = {"pso_per_plant": score(prob, plants, opt)}
    scores.update({k: score(prob, plants, v) for k, v in rules.items()})
    for tag, G in learned.items():
        scores[tag] = score(prob, plants, G)
    stack = np.stack([np.where(v["feasible"], v["iae"], np.inf) for v in scores.values()])
    best = stack.min(axis=0)
    rows = [summarise(k, v, best) for k, v in scores.items()]
    # learned rules across seeds, per algorithm: per-seed medians, and counts against the rules
    agg, beats = {}, {}
    for algo in args.algos:
        mine = [r for r in rows if TAG.match(r["method"]) and r["method"].startswith(algo)]
        agg[algo] = {
            "median_ratio_seeds": [r["median_ratio"] for r in mine],
            "fraction_feasible_seeds": [r["fraction_feasible"] for r in mine],
        }
        beats[algo] = {}
        for name in ("amigo", "simc"):
            r = next(x for x in rows if x["method"] == name)
            beats[algo][name] = {
                "seeds_with_lower_median_ratio": int(
                    sum(p["median_ratio"] < r["median_ratio"] for p in mine)
                ),  # fmt: skip
                "seeds_with_higher_feasible_fraction": int(
                    sum(p["fraction_feasible"] > r["fraction_feasible"] for p in mine)
                ),
                "seeds_with_lower_feasible_only_ratio": int(
                    sum(
                        p["median_ratio_feasible_only"] < r["median_ratio_feasible_only"]
                        for p in mine
                    )
                ),
            }
    out = {
        "settings": {
            "seeds": args.seeds,
            "episodes_per_seed": args.episodes,
            "algos": args.algos,
            "structure": st,
            "n_heldout": len(plants),
            "opt": "pso",
            "opt_budget": args.opt_budget,
            "ms_max": prob.ms_max,
        },  # fmt: skip
        "timing_s": {"train": t_train, "optimiser": t_opt, "train_per_policy": train_s},
        "rows": rows,
        "learned_across_seeds": agg,
        "learned_vs_rules": beats,
        "plants": [{"K": p.K, "T": p.T, "L": p.L, "tau": p.tau} for p in plants],
        "per_plant": {
            k: {kk: np.asarray(vv).tolist() for kk, vv in v.items()} for k, v in scores.items()
        },  # fmt: skip
        "best_iae": best.tolist(),
        "provenance": provenance(),
    }
    write_json(args.out / f"results{suffix}.json", to_jsonable(out))
    lines = [
        f"# Learned {st.upper()} rules for FOPTD plants (Ms <= {prob.ms_max:g})",
        "",
        f"{'/'.join(a.upper() for a in args.algos)}, {args.seeds} training seeds x "
        f"{args.episodes} episodes each; {len(plants)} held-out "
        f"plants; per-plant PSO with {args.opt_budget} evaluations. Ratio = normalised load "
        "IAE / best feasible IAE found for that plant by any method (infeasible designs keep "
        "their IAE in `median ratio`, count as inf in `feasible-only`).",
        "",
        "| method | median ratio | median ratio (feasible only) | 90% ratio | median Ms | "
        "max Ms | fraction feasible |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['method']} | {r['median_ratio']:.3f} | {r['median_ratio_feasible_only']:.3f} "
            f"| {r['q90_ratio']:.3f} | {r['median_ms']:.3f} | {r['max_ms']:.3f} | "
            f"{r['fraction_feasible']:.2f} |"
        )
    lines += ["", "Learned rules vs AMIGO and SIMC (number of training seeds out of "
              f"{args.seeds}, per algorithm): `{json.dumps(beats)}`", ""]  # fmt: skip
    (args.out / f"report{suffix}.md").write_text("\n".join(lines), encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
