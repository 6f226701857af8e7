"""PID vs FOPID vs ADRC on the Delta robot: the payload sweep of the tuned designs.

Reads the records of ``pidgym campaign delta-structures --out DIR`` (each structure tuned by
PSO-DE and DE, 2500 evaluations, 10 seeds, robust scenario) and re-scores every run's best
gains on the robust scenario with the plant payload set to 0, 0.25 and 0.5 kg (the
controller's model keeps Table I's 0.1 kg), on 20 held-out noise seeds each — the problem's
own held-out machinery, so the noise seeds are the ones every campaign's held-out score uses.
Writes ``DIR/structures_sweep.csv``, ``.json``, ``.md`` and ``DIR/figures/structures_*.png``.

Usage::

    pidgym campaign delta-structures --out docs/results/delta-structures
    python scripts/delta_structures_study.py docs/results/delta-structures
"""

from __future__ import annotations

import argparse
import csv
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from pidgym.jsonio import write_json
from pidgym.problems import make_problem, record_and_heldout
from pidgym.tuning.runner import tuning_noise_seed

PAYLOADS = (0.0, 0.25, 0.5)
LABELS = {"delta-tracking": "PID", "delta-fopid": "FOPID", "delta-adrc": "ADRC"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign", type=Path, help="folder of pidgym campaign delta-structures")
    ap.add_argument("--heldout", type=int, default=20, help="noise seeds per payload")
    args = ap.parse_args()
    runs = [json.loads(line) for line in (args.campaign / "runs.jsonl").read_text().splitlines()]
    runs = [r for r in {r["run_id"]: r for r in runs}.values() if r.get("status") == "ok"]
    rows = []
    for payload in PAYLOADS:
        for r in runs:
            prob = make_problem(
                r["problem"], **{**r["spec"]["problem_options"], "payload": payload}
            )
            x = np.asarray(r["best_x"], dtype=float)
            _, ho = record_and_heldout(prob, x, args.heldout, tuning_noise_seed(r["seed"]))
            freq = (r.get("evaluate") or {}).get("frequency") or {}
            rows.append(
                {
                    "structure": LABELS.get(r["problem"], r["problem"]),
                    "optimizer": r["optimizer"],
                    "seed": r["seed"],
                    "payload_kg": payload,
                    "tuning_cost_deg": r["best_cost"],
                    "heldout_median_deg": ho["median"],
                    "heldout_max_deg": ho["max"],
                    "diverged": ho["diverged"],
                    "phase_margin_deg": freq.get("phase_margin_deg"),
                    "crossover_rad_s": freq.get("crossover_rad_s"),
                    "max_t_db": freq.get("max_t_db"),
                    "max_s_db": freq.get("max_s_db"),
                    "gains": r["best_gains"],
                }
            )
        print(f"payload {payload} kg: {len(runs)} designs re-scored")
    out = args.campaign
    write_json(out / "structures_sweep.json", {"rows": rows, "payloads": PAYLOADS})
    keys = [k for k in rows[0] if k != "gains"]
    with open(out / "structures_sweep.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, keys)
        w.writeheader()
        for row in rows:
            w.writerow({k: row[k] for k in keys})
    (out / "structures_sweep.md").write_text(summary(rows), encoding="utf-8")
    plot(rows, out / "figures" / "structures_payload_sweep.png")
    print(summary(rows))


def summary(rows: list[dict]) -> str:
    """Median (IQR) over seeds of the held-out median RMS joint error, per structure, optimiser
    and payload, with the median margins of the designs."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["structure"], r["optimizer"], r["payload_kg"])].append(r)
    lines = [
        "| structure | optimiser | payload (kg) | held-out RMS joint error, deg: median [IQR] "
        "| worst design | diverged | tuning cost (median) | PM (deg) | ω_cg (rad/s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def med(v):
        v = [x for x in v if x is not None]
        return float(np.median(v)) if v else None

    def f(v, d=4):
        return "-" if v is None else f"{v:.{d}g}"

    for (st, opt, p), rs in sorted(groups.items()):
        ho = np.array([r["heldout_median_deg"] for r in rs])
        q1, m, q3 = np.percentile(ho, [25, 50, 75])
        lines.append(
            f"| {st} | {opt} | {p:g} | {m:.4g} [{q1:.4g}, {q3:.4g}] | {ho.max():.4g} | "
            f"{sum(r['diverged'] for r in rs)} | {f(med([r['tuning_cost_deg'] for r in rs]))} | "
            f"{f(med([r['phase_margin_deg'] for r in rs]))} | "
            f"{f(med([r['crossover_rad_s'] for r in rs]))} |"
        )
    lines += [
        "",
        "Pairwise tests between structures on the held-out score (paired by seed, Wilcoxon "
        "signed-rank, Holm-corrected within each payload; `pidgym.tuning.stats.pairwise`):",
        "",
        "| payload (kg) | a | b | median a | median b | p | Holm p | lower |",
        "|---|---|---|---|---|---|---|---|",
    ]
    from pidgym.tuning.stats import pairwise

    for p in sorted({r["payload_kg"] for r in rows}):
        samples: dict[str, dict[int, float]] = defaultdict(dict)
        for r in rows:
            if r["payload_kg"] == p:
                samples[f"{r['structure']} ({r['optimizer']})"][r["seed"]] = r["heldout_median_deg"]
        for t in pairwise(samples):
            lines.append(
                f"| {p:g} | {t['a']} | {t['b']} | {f(t['median_a'])} | {f(t['median_b'])} | "
                f"{f(t.get('pvalue'), 3)} | {f(t.get('p_holm'), 3)} | {t.get('better') or '-'} |"
            )
    return "\n".join(lines) + "\n"


def plot(rows: list[dict], path: Path) -> Path:
    """Box plots of the held-out median RMS joint error per structure, one panel per payload."""
    from matplotlib.figure import Figure

    from pidgym.viz.common import save_figure

    fig = Figure(figsize=(11, 4))
    axes = fig.subplots(1, len(PAYLOADS), sharey=True)
    for ax, p in zip(axes, PAYLOADS, strict=True):
        labels, data = [], []
        for st in ("PID", "FOPID", "ADRC"):
            for opt in sorted({r["optimizer"] for r in rows}):
                v = [
                    r["heldout_median_deg"]
                    for r in rows
                    if r["structure"] == st and r["optimizer"] == opt and r["payload_kg"] == p
                ]
                if v:
                    labels.append(f"{st}\n{opt}")
                    data.append(v)
        ax.boxplot(data)
        ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=7)
        ax.set_title(f"payload {p:g} kg")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("held-out RMS joint error (deg)")
    fig.suptitle("Delta robot, robust scenario: tuned PID vs FOPID vs ADRC (10 seeds each)")
    return save_figure(fig, path)


if __name__ == "__main__":
    main()
