"""``pidgym evaluate exo`` and ``pidgym reproduce exo``: the exoskeleton's command hooks (see
:mod:`pidgym.systems.delta.cli` for the hooks a plant's command module defines)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.cli_common import (
    check_out_dir,
    check_out_file,
    fmt,
    parse_kv,
    seed_int,
    table,
    write_result,
)
from pidgym.errors import ConfigError
from pidgym.problems import make_problem, record_at
from pidgym.systems.exo.paper import PAPER_TABLE_III, PAPER_TABLE_IV
from pidgym.systems.exo.pid import GAIN_NAMES, PAPER_ZN_GAINS
from pidgym.systems.exo.scenarios import METRIC_KEYS, PRESETS, TESTS, exo_ziegler_nichols


# ------------------------------------------------------------------------------- arguments
def add_evaluate_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``pidgym evaluate exo``."""
    p.add_argument(
        "--gains",
        required=True,
        help="kp1=…,ki1=…,kd1=…,kp2=…,ki2=…,kd2=… (joint 1 = shoulder), or kp=…,ki=…,kd=… "
        "for both joints (A/(N·m), A/(N·m·s), A·s/(N·m)); with --controller the structure's "
        "parameters per joint, e.g. kp1=…,ki1=…,lam1=…,kd1=…,mu1=…,kp2=…,… for fopid",
    )
    p.add_argument(
        "--controller",
        default="pid",
        help="controller structure per joint: pid (the exoskeleton's own, default), fopid, "
        "pid2dof, adrc or a registered plug-in",
    )
    p.add_argument(
        "--control-period",
        type=float,
        default=None,
        metavar="S",
        help="sampling period of a structure's discrete law, s (default: the RK4 step)",
    )
    p.add_argument("--test", choices=TESTS, default="step", help="human test motion (default step)")
    p.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default="default",
        help="model preset (default: default)",
    )
    p.add_argument(
        "--seed",
        type=seed_int,
        default=0,
        help="seed (recorded; the exoskeleton model has no random input)",
    )
    p.add_argument(
        "--json", type=Path, default=None, metavar="FILE", help="write the result as JSON"
    )


def add_reproduce_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``pidgym reproduce exo``."""
    p.add_argument(
        "--out",
        type=Path,
        default=Path("results/exo"),
        metavar="DIR",
        help="folder for the figures and the JSON summary (default results/exo)",
    )


def gains_from_text(text: str) -> np.ndarray:
    """``(6,)`` gains from ``kp1=…,…,kd2=…`` or a shared ``kp=…,ki=…,kd=…``."""
    kv = parse_kv(text, what="gain")
    if set(kv) == {"kp", "ki", "kd"}:
        return np.array([kv["kp"], kv["ki"], kv["kd"]] * 2)
    if set(kv) == set(GAIN_NAMES):
        return np.array([kv[n] for n in GAIN_NAMES])
    raise ConfigError(
        f"gains {sorted(kv)}: give either all of {list(GAIN_NAMES)} or exactly kp, ki, kd "
        "(shared by both joints)"
    )


def structure_gains_from_text(text: str, names: tuple[str, ...]) -> np.ndarray:
    """``(dim,)`` parameters of a structure from ``name=value`` pairs naming each of ``names``."""
    kv = parse_kv(text, what="gain")
    if set(kv) != set(names):
        missing = [n for n in names if n not in kv]
        extra = sorted(set(kv) - set(names))
        raise ConfigError(f"gains: give exactly {list(names)} (missing {missing}, unknown {extra})")
    return np.array([kv[n] for n in names])


def run_evaluate(args: argparse.Namespace) -> int:
    """Simulate one gain set and print (and optionally write) its metrics."""
    if args.json is not None:
        check_out_file(args.json, "--json")
    controller = getattr(args, "controller", "pid")
    opts: dict[str, Any] = {"preset": args.preset, "test": args.test}
    if controller != "pid" or getattr(args, "control_period", None) is not None:
        opts.update(controller=controller, control_period=args.control_period)
    problem = make_problem("exo", **opts)
    if problem.structure is None:
        gains = gains_from_text(args.gains)
    else:
        gains = structure_gains_from_text(args.gains, problem.space.names)
    rec = record_at(problem, gains, args.seed)
    rows = []
    for key in METRIC_KEYS:
        rows.append([key, *rec["metrics"][key]])
    print(
        f"exoskeleton, preset {args.preset!r}, {args.test} test, controller {controller!r}; "
        f"gains {rec['gains']}"
    )
    print(f"cost (eq. 33) = {fmt(rec['cost'])} rad²   diverged = {rec['diverged']}")
    print(table(["metric", "shoulder", "elbow"], rows))
    for key in METRIC_KEYS:
        if f"{key}_reason" in rec["metrics"]:
            print(f"  {key}: {rec['metrics'][key + '_reason']}")
    if args.json is not None:
        write_result(args.json, rec)
        print(f"wrote {args.json}")
    return 0


# ------------------------------------------------------------------------------- reproduce
def _controllers(preset: str) -> dict[str, np.ndarray]:
    out = {"paper Z-N": PAPER_ZN_GAINS.copy()}
    try:
        g, _ = exo_ziegler_nichols(preset)
        out["our Z-N"] = g
    except ConfigError as exc:
        print(f"  [{preset}] our Z-N procedure: {exc}")
    return out


TUNING_CAMPAIGN = "exo-paper"
"""The shipped campaign that ``pidgym reproduce exo --tune`` runs."""


def run_reproduce(args: argparse.Namespace) -> dict[str, tuple[Any, dict[str, Any]]]:
    """Step and sinusoid responses of the baselines in both presets, tables and figures.

    Returns the paper's Z-N design as ``label -> (gains, evaluate record)`` for the
    table of the tuning study (``--tune``)."""
    from pidgym.systems.exo.plots import plot_angles, plot_currents, plot_errors

    out = check_out_dir(Path(args.out), "--out")
    out.mkdir(parents=True, exist_ok=True)
    records: list[dict[str, Any]] = []
    print("Exoskeleton (RECONSTRUCTED plant: the paper's Table I is lost, so the numbers are not")
    print("expected to match the paper's; see docs/exoskeleton.md)\n")
    for preset in ("paper", "default"):
        ctrls = _controllers(preset)
        names = list(ctrls)
        gains = np.stack([ctrls[n] for n in names])
        for test in TESTS:
            problem = make_problem("exo", preset=preset, test=test)
            ctx = problem.default_context()
            batch = problem.evaluate(gains, [ctx] * len(names))
            res = batch.extra["sim"]
            rows = []
            for i, name in enumerate(names):
                rec = problem.record(gains, batch, i, 0)
                rec["controller"] = name
                records.append(rec)
                m = rec["metrics"]
                for j, joint in enumerate(("shoulder", "elbow")):
                    if test == "step":
                        rows.append(
                            [
                                joint,
                                name,
                                m["overshoot_pct"][j],
                                m["rise_time_s"][j],
                                m["mae_rad"][j],
                                m["rmse_rad"][j],
                                m["settling_time_s"][j],
                                m["peak_current_a"][j],
                                rec["cost"],
                            ]
                        )
                    else:
                        rows.append(
                            [
                                joint,
                                name,
                                m["mae_rad"][j],
                                m["rmse_rad"][j],
                                m["max_error_rad"][j],
                                m["peak_current_a"][j],
                                rec["cost"],
                            ]
                        )
            for joint in ("shoulder", "elbow"):
                if test == "step":
                    pt = PAPER_TABLE_III[joint]
                    rows.append(
                        [
                            joint,
                            "PAPER Normal-PID",
                            pt["overshoot_pct"],
                            pt["rise_time_s"],
                            pt["mae_rad"],
                            pt["rmse_rad"],
                            None,
                            None,
                            None,
                        ]
                    )
                else:
                    pt4 = PAPER_TABLE_IV[joint]
                    rows.append(
                        [
                            joint,
                            "PAPER Normal-PID",
                            pt4["mae_rad"],
                            pt4["rmse_rad"],
                            pt4["col_c"],
                            None,
                            None,
                        ]
                    )
            if test == "step":
                head = [
                    "joint",
                    "controller",
                    "overshoot %",
                    "rise s",
                    "MAE rad",
                    "RMSE rad",
                    "settle s",
                    "peak A",
                    "eq.33",
                ]
                title = "Table III (step)"
            else:
                head = [
                    "joint",
                    "controller",
                    "MAE rad",
                    "RMSE rad",
                    "max err rad",
                    "peak A",
                    "eq.33",
                ]
                title = "Table IV (sinusoid; paper column C unidentified, shown under max err)"
            print(f"== preset {preset!r}: {title} ==")
            print(table(head, rows))
            print()
            q_m = {n: res.q_m[i] for i, n in enumerate(names)}
            cur = {n: res.current[i] for i, n in enumerate(names)}
            q_h = res.q_h[0]
            figs = {"step": (8, 9), "sinusoid": (10, 11)}[test]
            for j, fig_no in enumerate(figs):
                plot_angles(
                    res.t,
                    q_h,
                    q_m,
                    j,
                    f"{test} response, {('shoulder', 'elbow')[j]} (cf. Fig. {fig_no}), "
                    f"preset {preset}",
                    out / f"{preset}_fig{fig_no}_{test}_{('shoulder', 'elbow')[j]}.png",
                )
            plot_errors(
                res.t,
                q_h,
                q_m,
                f"{test} tracking errors, preset {preset}",
                out / f"{preset}_{test}_errors.png",
            )
            plot_currents(
                res.t,
                cur,
                f"{test} motor currents, preset {preset}",
                out / f"{preset}_{test}_currents.png",
            )
    write_result(out / "exo_reproduce.json", {"results": records})
    print(f"figures and exo_reproduce.json written to {out}")
    zn = next(
        r
        for r in records
        if r["preset"] == "default" and r["test"] == "step" and r["controller"] == "paper Z-N"
    )
    return {"paper Z-N": (zn["gains"], zn)}
