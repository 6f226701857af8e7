"""Numbers behind docs/controllers.md: Oustaloup error, discrete FOPID error, Monje figures,
and the robust Delta episode for PID, FOPID, 2-DOF PID and ADRC (issue 13).

Usage::

    python scripts/controller_structures.py [--skip-delta]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pidgym.controllers.fopid import FOPID
from pidgym.controllers.oustaloup import accuracy_band, default_band, oustaloup_response
from pidgym.controllers.pid import PAPER_GAINS
from pidgym.systems.delta.monje_structures import monje_evaluate_fopid

KP, KI, KD = (float(np.ravel(a)[0]) for a in (PAPER_GAINS.kp, PAPER_GAINS.ki, PAPER_GAINS.kd))


def _err(ratio: np.ndarray) -> tuple[float, float]:
    return (
        float(np.abs(20 * np.log10(np.abs(ratio))).max()),
        float(np.abs(np.degrees(np.angle(ratio))).max()),
    )


def oustaloup_table(ts: float = 1e-3) -> None:
    print("Oustaloup N=4, default band: max |error| in the accuracy band (dB, deg)")
    for wc in (50.0, 86.6, 150.0):
        wb, wh = default_band(wc, ts)
        lo, hi = accuracy_band(wc, ts)
        w = np.logspace(np.log10(lo), np.log10(hi), 3000)
        cells = []
        for a in (0.1, 0.3, 0.5, 0.7, 0.9):
            db, deg = _err(oustaloup_response([a], w, wb, wh)[0] / (1j * w) ** a)
            cells.append(f"a={a}: {db:.3f} dB {deg:.2f} deg")
        print(
            f"  wc={wc:6.1f} band=[{wb:.3g}, {wh:.4g}] acc=[{lo:.3g}, {hi:.4g}]  "
            + "; ".join(cells)
        )


def discrete_fopid_error(ts: float = 1e-3) -> None:
    st = FOPID()
    lo, hi = accuracy_band(st.omega_c, ts)
    w = np.logspace(np.log10(lo), np.log10(hi), 500)
    for lam, mu in ((0.9, 1.1), (1.1, 0.9), (0.7, 1.3)):
        P = np.array([[KP, KI, lam, KD, mu]])
        d = _err(st.discretize(P, ts).response(w) / st.frequency_response(P, w))
        print(f"  discrete (Tustin) FOPID lam={lam} mu={mu}: {d[0]:.3f} dB, {d[1]:.2f} deg")


def monje_table() -> None:
    P = np.array([[KP, KI, 1.0, KD, 1.0], [KP, KI, 0.9, KD, 1.1], [KP, KI, 1.1, KD, 0.9]])
    r = monje_evaluate_fopid(P)
    for i, (lam, mu) in enumerate(P[:, [2, 4]]):
        print(
            f"  lam={lam} mu={mu}: PM={r.phase_margin_deg[i]:.2f} deg"
            f" wcg={r.crossover_rad_s[i]:.2f}"
            f" dphi/dw={r.phase_slope[i]:.2e} rad/(rad/s) J={r.flat_phase_j[i]:.4f}"
            f" max|T|={r.max_t_db[i]:.2f} dB max|S|={r.max_s_db[i]:.2f} dB"
            f" stable={bool(r.stable[i])} viol={np.round(r.violations[i], 3).tolist()}"
        )


def delta_robust() -> None:
    from pidgym.systems.delta.robot import stack_params
    from pidgym.systems.delta.scenarios import make_scenario
    from pidgym.systems.delta.simulate import simulate_delta, simulate_delta_structure

    sc = make_scenario("robust")
    pv = stack_params([sc.plant], 1)

    def show(name, run, dt):
        m = run.tracking_metrics(pv)
        print(
            f"  {name:34s} rms_joint_deg={np.round(m['rms_joint_deg'][0], 4).tolist()}"
            f" max_joint_deg={np.round(m['max_joint_deg'][0], 3).tolist()}"
            f" peak_torque={np.round(m['peak_torque_nm'][0], 2).tolist()}"
            f" diverged={bool(run.diverged[0])} ({dt:.2f} s)"
        )
        return m

    t = time.time()
    m0 = show("pid eq. 32 (simulate_delta)", simulate_delta(PAPER_GAINS, sc, 0), time.time() - t)
    cases = [
        ("fopid lam=mu=1", "fopid", [KP, KI, 1.0, KD, 1.0], {}),
        ("fopid lam=0.9 mu=1.1", "fopid", [KP, KI, 0.9, KD, 1.1], {}),
        ("fopid lam=1.1 mu=0.9", "fopid", [KP, KI, 1.1, KD, 0.9], {}),
        ("pid2dof b=c=1", "pid2dof", [KP, KI, KD, 1.0, 1.0], {}),
    ]
    for wc in (50.0, 60.0, 80.0):
        for k in (3.0, 4.0, 5.0):
            cases.append(
                (
                    f"adrc wc={wc:g} wo={k * wc:g} rate",
                    "adrc",
                    [1.0, wc, k * wc],
                    {"reference_rate": True},
                )
            )
    cases.append(("adrc wc=60 wo=240 set-point form", "adrc", [1.0, 60.0, 240.0], {}))
    for name, st, row, opts in cases:
        t = time.time()
        run = simulate_delta_structure(st, [row], sc, 0, **opts)
        m = show(name, run, time.time() - t)
        if name == "fopid lam=mu=1":
            same = all(np.array_equal(m[k], m0[k]) for k in m0)
            print(f"    metrics identical to simulate_delta: {same}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-delta", action="store_true")
    args = ap.parse_args()
    oustaloup_table()
    discrete_fopid_error()
    print("Monje figures (paper eq. 32 gains, Tf = 0.0041 s):")
    monje_table()
    if not args.skip_delta:
        print("Robust scenario (Table V plant, Table I model, noise, disturbance):")
        delta_robust()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
