"""``pidgym evaluate delta`` and ``pidgym reproduce delta``: the Delta's command hooks.

The hooks every plant's command module defines (named by its catalogue's ``COMMANDS``):
``add_evaluate_arguments``/``run_evaluate`` and ``add_reproduce_arguments``/``run_reproduce``;
``TUNING_CAMPAIGN`` names the shipped campaign of ``pidgym reproduce delta --tune``.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.cli_common import (
    check_out_dir,
    check_out_file,
    fmt,
    parse_kv,
    require_keys,
    seed_int,
    table,
    write_result,
)
from pidgym.controllers.pid import PIDGains, tf_eq23
from pidgym.errors import ConfigError
from pidgym.jsonio import atomic_write_text
from pidgym.problems import make_problem, record_at
from pidgym.systems.delta.episode import cartesian_errors_mm, evaluate_delta, joint_errors_deg
from pidgym.systems.delta.monje import MonjeSpec
from pidgym.systems.delta.paper import (
    PAPER_STANDARD,
    PAPER_TABLES,
    paper_controllers,
)
from pidgym.systems.delta.path import check_trajectory_size
from pidgym.systems.delta.record import delta_record
from pidgym.systems.delta.scenarios import make_scenario


# ------------------------------------------------------------------------------- arguments
def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    """Scenario flags shared by ``evaluate`` and ``reproduce``."""
    p.add_argument(
        "--payload",
        type=float,
        default=None,
        metavar="KG",
        help="plant payload m4 in kg (the controller's model keeps Table I)",
    )
    p.add_argument(
        "--no-feedforward",
        action="store_true",
        help="drop the desired-acceleration feed-forward of eq. 21",
    )
    p.add_argument(
        "--waypoints",
        type=Path,
        default=None,
        metavar="FILE",
        help="CSV of waypoints with header t,x,y,z (s, m); default Table III",
    )
    p.add_argument("--seed", type=seed_int, default=0, help="measurement-noise seed (default 0)")


def add_evaluate_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``pidgym evaluate delta``."""
    p.add_argument(
        "--gains",
        required=True,
        help="standard form kp=…,ti=…,td=…[,tf=…] (Tf from eq. 23 when omitted), "
        "or with --form parallel kp=…,ki=…,kd=…[,tf=…]",
    )
    p.add_argument("--form", choices=("standard", "parallel"), default="standard")
    p.add_argument(
        "--controller",
        default="pid",
        metavar="NAME",
        help="controller structure: pid (default), pid2dof, fopid, adrc or a plug-in; "
        "--gains then names its parameters (fopid: kp,ki,lam,kd,mu[,tf]; adrc: b0,omega_c,omega_o)",
    )
    p.add_argument("--scenario", choices=("nominal", "robust", "payload"), default="robust")
    add_scenario_arguments(p)
    p.add_argument(
        "--json", type=Path, default=None, metavar="FILE", help="write the result as JSON"
    )


def add_reproduce_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``pidgym reproduce delta``."""
    p.add_argument(
        "--out",
        type=Path,
        default=Path("results/delta"),
        metavar="DIR",
        help="folder for figures, CSV and JSON (default results/delta)",
    )
    p.add_argument("--seed", type=seed_int, default=0, help="measurement-noise seed (default 0)")


# ------------------------------------------------------------------------------- helpers
def gains_from_text(text: str, form: str) -> tuple[PIDGains, bool]:
    """Parse ``--gains`` in the given form: scalar :class:`PIDGains` and whether Tf was given."""
    values = parse_kv(text, what="gain")
    if form == "standard":
        require_keys(values, ("kp", "ti", "td"), ("tf",))
        tf = values.get("tf", float(tf_eq23(values["ti"], values["td"])))
        return PIDGains.standard(values["kp"], values["ti"], values["td"], tf), "tf" in values
    if form == "parallel":
        require_keys(values, ("kp", "ki", "kd"), ("tf",))
        g = PIDGains.parallel(values["kp"], values["ki"], values["kd"], values.get("tf"))
        return g, "tf" in values
    raise ConfigError(f"unknown gain form {form!r}; valid: standard, parallel")


def problem_options_from_args(args: argparse.Namespace, tf_given: bool) -> dict[str, Any]:
    """Options of the ``delta`` problem from the command line's scenario flags."""
    opts: dict[str, Any] = {"scenario": args.scenario, "tf": "free" if tf_given else "eq23"}
    if getattr(args, "no_feedforward", False):
        opts["feedforward"] = False
    if getattr(args, "waypoints", None) is not None:
        opts["waypoints"] = str(args.waypoints)
    if getattr(args, "payload", None) is not None:
        opts["payload"] = float(args.payload)
    if "waypoints" in opts:
        from pidgym.systems.delta.path import Waypoints

        wp = Waypoints.from_csv(args.waypoints)
        check_trajectory_size(wp.t_end, 1e-3, "--waypoints", source=str(args.waypoints))
    return opts


# ------------------------------------------------------------------------------- evaluate
def run_evaluate(args: argparse.Namespace) -> int:
    """``pidgym evaluate delta``: one gain set, one scenario; prints and optionally writes JSON."""
    if args.json is not None:
        check_out_file(args.json, "--json")
    if args.controller != "pid":
        return _evaluate_structure(args)
    g, tf_given = gains_from_text(args.gains, args.form)
    problem = make_problem("delta", **problem_options_from_args(args, tf_given))
    x = [float(g.kp), float(g.ti), float(g.td)] + ([float(g.tf)] if tf_given else [])
    rec = record_at(problem, np.array(x), args.seed)
    return _print_and_write(args, rec, problem.default_context())


def _evaluate_structure(args: argparse.Namespace) -> int:
    """``pidgym evaluate delta --controller NAME --gains …`` (any controller structure)."""
    values = parse_kv(args.gains, what="gain")
    opts = problem_options_from_args(args, False)
    opts["controller"] = args.controller
    if "tf" in values:
        opts["tf"] = float(values.pop("tf"))
    problem = make_problem("delta", **opts)
    require_keys(values, problem.space.names)
    x = np.array([values[n] for n in problem.space.names])
    rec = record_at(problem, x, args.seed)
    return _print_and_write(args, rec, problem.default_context())


def _print_and_write(args: argparse.Namespace, rec: dict[str, Any], sc: Any) -> int:
    gr = rec["gains"]
    print(f"Delta robot, scenario {sc.name!r}, seed {args.seed}, controller {args.controller}")
    if args.controller == "pid":
        print(
            f"gains: Kp={fmt(gr['kp'])} Ti={fmt(gr['ti'])} s Td={fmt(gr['td'])} s "
            f"Tf={fmt(gr['tf'])} s (Ki={fmt(gr['ki'])}, Kd={fmt(gr['kd'])})"
        )
    else:
        print("parameters: " + ", ".join(f"{k}={fmt(v)}" for k, v in gr.items()))
    f = rec["frequency"]
    if f is None:
        print(f"frequency: {rec.get('frequency_reason')}")
    else:
        print(
            f"frequency: PM {fmt(f['phase_margin_deg'])} deg at {fmt(f['crossover_rad_s'])} "
            f"rad/s, sup|T(w>=350)| {fmt(f['max_t_db'])} dB, sup|S(w<=10)| "
            f"{fmt(f['max_s_db'])} dB, J {fmt(f['flat_phase_j'])}, feasible {f['feasible']}"
        )
    if rec["diverged"]:
        print(f"DIVERGED at t = {fmt(rec['diverged_at_s'])} s; cost = {fmt(rec['cost'])} (penalty)")
    else:
        m = rec["metrics"]
        print(
            table(
                ["metric", "1 / x", "2 / y", "3 / z"],
                [
                    ["RMS joint error (deg)", *m["rms_joint_deg"]],
                    ["max joint error (deg)", *m["max_joint_deg"]],
                    ["RMS Cartesian error (mm)", *m["rms_cartesian_mm"]],
                    ["max Cartesian error (mm)", *m["max_cartesian_mm"]],
                    ["peak torque (N·m)", *m["peak_torque_nm"]],
                ],
            )
        )
        print(f"cost (mean RMS joint error, deg): {fmt(rec['cost'])}")
    if args.json is not None:
        write_result(args.json, rec)
        print(f"wrote {args.json}")
    return 0


# ------------------------------------------------------------------------------- reproduce
TUNING_CAMPAIGN = "delta-paper"
"""The shipped campaign that ``pidgym reproduce delta --tune`` runs."""


def run_reproduce(args: argparse.Namespace) -> dict[str, tuple[Any, dict[str, Any]]]:
    """``pidgym reproduce delta``: Tables IV and VI side by side, Figs. 6-14, CSV and JSON.

    Returns the paper's printed design as ``label -> (gains, evaluate record)``
    for the table of the tuning study (``--tune``)."""
    from pidgym.systems.delta.frequency_plots import plot_frequency_figures
    from pidgym.systems.delta.plots import plot_reference, plot_tracking_errors

    out: Path = check_out_dir(args.out, "--out")
    out.mkdir(parents=True, exist_ok=True)
    ctrls = paper_controllers()
    labels = {"paper": "robust PID (paper eq. 32)", "ref2": "method of ref. [2]"}
    cases = [
        ("nominal", "Table IV", make_scenario("nominal")),
        ("nominal-noff", "Table IV (no feed-forward)", make_scenario("nominal", feedforward=False)),
        ("robust", "Table VI", make_scenario("robust")),
    ]
    names = list(ctrls)
    g_all = PIDGains.parallel(
        np.array([float(ctrls[n].kp) for n in names]),
        np.array([float(ctrls[n].ki) for n in names]),
        np.array([float(ctrls[n].kd) for n in names]),
        np.array([float(ctrls[n].tf) for n in names]),
    )
    records: list[dict[str, Any]] = []
    rows: list[list[Any]] = []
    series: dict[str, Any] = {}
    for case, table_name, sc in cases:
        batch = evaluate_delta(
            g_all, [sc] * len(names), np.full(len(names), args.seed), keep_series=True
        )
        ((idx, run),) = batch.extra["runs"]
        series[case] = (run, joint_errors_deg(run), cartesian_errors_mm(run, [sc] * len(names)))
        for i, n in enumerate(names):
            rec = delta_record(ctrls[n], sc, args.seed, batch, i, sampled=False)
            rec["controller"] = n
            rec["case"] = case
            paper_key = ("nominal" if case.startswith("nominal") else case, n)
            paper_cart, paper_joint = PAPER_TABLES[paper_key]
            rec["paper"] = {
                "table": table_name,
                "rms_cartesian_mm": paper_cart,
                "rms_joint_deg": paper_joint,
            }
            records.append(rec)
            m = rec["metrics"]
            rows.append(
                [f"{case}: {labels[n]}", "ours", *m["rms_cartesian_mm"], *m["rms_joint_deg"]]
            )
            rows.append(["", f"paper {table_name.split(' (')[0]}", *paper_cart, *paper_joint])
    print("Delta robot: RMS tracking errors, ours vs the paper (Cartesian mm, joint deg)")
    print(table(["case / controller", "source", "X", "Y", "Z", "θ1", "θ2", "θ3"], rows))
    print()
    print("Frequency-domain figures (L = C/s², eq. 20)")
    frows = []
    for n in names:
        rec = next(r for r in records if r["controller"] == n)
        f = rec["frequency"]
        frows.append(
            [
                labels[n],
                f["phase_margin_deg"],
                f["crossover_rad_s"],
                f["max_t_db"],
                f["max_s_db"],
                f["flat_phase_j"],
                ",".join(k for k, v in f["violations"].items() if v > 0) or "none",
            ]
        )
    print(
        table(
            [
                "controller",
                "PM (deg)",
                "w_cg (rad/s)",
                "sup|T| (dB)",
                "sup|S| (dB)",
                "J",
                "violated",
            ],
            frows,
        )
    )
    print("paper: PM 54.9 deg at 76.6 rad/s, |T(j350)| -17.1 dB, |S(j10)| -25.6 dB (Figs. 6-8)")
    print("note: with feed-forward the nominal case is almost error-free")
    print("      (docs/notes/delta.md §6.3);")
    print("      the no-feed-forward row reproduces Table IV's pattern and ~3x ratio;")
    print("      Table VI is reproduced by the robust case.")
    # files
    with open(out / "delta_reproduction.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "case",
                "controller",
                "source",
                "rms_x_mm",
                "rms_y_mm",
                "rms_z_mm",
                "rms_theta1_deg",
                "rms_theta2_deg",
                "rms_theta3_deg",
            ]
        )
        for rec in records:
            m = rec["metrics"]
            w.writerow(
                [
                    rec["case"],
                    rec["controller"],
                    "ours",
                    *m["rms_cartesian_mm"],
                    *m["rms_joint_deg"],
                ]
            )
            w.writerow(
                [
                    rec["case"],
                    rec["controller"],
                    "paper",
                    *rec["paper"]["rms_cartesian_mm"],
                    *rec["paper"]["rms_joint_deg"],
                ]
            )
    write_result(out / "delta_reproduction.json", {"seed": args.seed, "records": records})
    figs = {}
    figs.update(plot_frequency_figures({labels[n]: ctrls[n] for n in names}, out, MonjeSpec()))
    run0 = series["nominal"][0]
    figs.update(plot_reference(run0.reference, out))
    t = run0.reference.t
    for case, fig_c, fig_j in (("nominal-noff", 11, 12), ("robust", 13, 14)):
        _, ej, ec = series[case]
        title = "nominal, no feed-forward" if case == "nominal-noff" else "robustness case"
        figs[f"fig{fig_c}"] = plot_tracking_errors(
            t,
            {labels[n]: ec[i] for i, n in enumerate(names)},
            out / f"fig{fig_c}_cartesian_error_{case}.png",
            kind="cartesian",
            title=f"Cartesian tracking error, {title} (Fig. {fig_c})",
        )
        figs[f"fig{fig_j}"] = plot_tracking_errors(
            t,
            {labels[n]: ej[i] for i, n in enumerate(names)},
            out / f"fig{fig_j}_joint_error_{case}.png",
            kind="joint",
            title=f"Joint tracking error, {title} (Fig. {fig_j})",
        )
    atomic_write_text(out / "figures.txt", "\n".join(str(p) for p in figs.values()) + "\n")
    print(
        f"\nwrote {out / 'delta_reproduction.csv'}, {out / 'delta_reproduction.json'} and "
        f"{len(figs)} figures in {out}"
    )
    sys.stdout.flush()
    paper = next(r for r in records if r["controller"] == "paper" and r["case"] == "robust")
    return {"paper eq. 32": (PAPER_STANDARD, paper)}


__all__ = [
    "PAPER_STANDARD",
    "PAPER_TABLES",
    "TUNING_CAMPAIGN",
    "add_evaluate_arguments",
    "add_reproduce_arguments",
    "gains_from_text",
    "paper_controllers",
    "run_evaluate",
    "run_reproduce",
]
