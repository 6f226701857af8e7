"""A plug-in controller structure on the Delta with default options.

A PI with a lead filter, ``C(s) = (Kp + Ki/s)(Td s + 1)/(α Td s + 1)``, is registered through
``pidgym.controllers.structures.register_structure`` in this test only. With the Delta
problem's default options it is simulated, scored with the frequency figures computed from
its own ``C(jω)`` and tuned for a few evaluations. Independent facts: python-control's
``margin`` of ``L = C/s²`` (phase margin and crossover), the structure's own realisation
against its ``C(jω)`` (Tustin: ``C_d(e^{jωts}) ≈ C(jω)`` well below Nyquist), and the
generic path reproducing the closed forms of the built-in structures.
"""

from __future__ import annotations

import json
from typing import Any

import control
import numpy as np
import pytest

from pidgym.controllers import structures
from pidgym.controllers.structure_base import (
    N_IN,
    ControllerStructure,
    DiscreteController,
    Parameter,
    c2d_batch,
)
from pidgym.systems.delta.monje_structures import (
    monje_evaluate_response,
    monje_evaluate_structure,
)
from pidgym.systems.delta.problem import DeltaProblem


class LeadPI(ControllerStructure):
    """PI with a lead filter (test plug-in): ``(Kp + Ki/s)(Td s + 1)/(α Td s + 1)``."""

    name = "lead_pi"

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        return (
            Parameter("kp", "1/s^2", 100.0, 1e4, True, "proportional gain"),
            Parameter("ki", "1/s^3", 10.0, 1e5, True, "integral gain"),
            Parameter("td", "s", 5e-3, 0.2, True, "lead time constant"),
            Parameter("alpha", "-", 0.05, 0.5, False, "lead ratio"),
        )

    def frequency_response(self, P: Any, omega: Any) -> np.ndarray:
        P = self.check(P)
        kp, ki, td, al = (P[:, i : i + 1] for i in range(4))
        s = 1j * np.asarray(omega, dtype=float)[None, :]
        return (kp + ki / s) * (td * s + 1.0) / (al * td * s + 1.0)

    def discretize(self, P: Any, ts: float) -> DiscreteController:
        P = self.check(P)
        n = P.shape[0]
        kp, ki, td, al = (P[:, i] for i in range(4))
        tl = al * td
        a = np.zeros((n, 2, 2))
        a[:, 1, 0] = ki / tl
        a[:, 1, 1] = -1.0 / tl
        b = np.zeros((n, 2, 1))
        b[:, 0, 0] = 1.0
        b[:, 1, 0] = kp / tl
        c = np.stack([ki / al, 1.0 - 1.0 / al], axis=1)[:, None, :]
        d = (kp / al)[:, None, None]
        ad, bd, cd, dd = c2d_batch(a, b, c, d, ts, "tustin")
        bfull = np.zeros((n, 2, N_IN))
        bfull[:, :, 0] = bd[:, :, 0]
        dfull = np.zeros((n, N_IN))
        dfull[:, 0] = dd[:, 0, 0]
        integ = np.zeros((n, 2))
        integ[:, 0] = 1.0
        return DiscreteController(
            ad, bfull, np.zeros((n, 2)), cd[:, 0, :], dfull, integ, float(ts), "tustin"
        )


ROW = [1800.0, 900.0, 0.04, 0.2]


@pytest.fixture
def lead_pi():
    structures.register_structure("lead_pi", LeadPI)
    yield LeadPI()
    structures.STRUCTURES.remove("lead_pi")


def test_realisation_matches_its_own_frequency_response(lead_pi):
    dc = lead_pi.discretize([ROW], 1e-3)
    w = np.array([1.0, 10.0, 80.0])
    np.testing.assert_allclose(dc.response(w), lead_pi.frequency_response([ROW], w), rtol=2e-3)


def test_frequency_figures_come_from_the_structures_own_response(lead_pi):
    res = monje_evaluate_structure("lead_pi", [ROW])
    kp, ki, td, al = ROW
    s = control.tf("s")
    L = (kp + ki / s) * (td * s + 1) / (al * td * s + 1) / s**2
    _, pm, _, wcp = control.margin(L)
    assert res.phase_margin_deg[0] == pytest.approx(pm, rel=1e-6)
    assert res.crossover_rad_s[0] == pytest.approx(wcp, rel=1e-6)
    assert bool(res.stable[0]) and res.violations[0, 0] == 0.0
    # python-control's closed-loop poles agree with the argument-principle stability test
    assert np.all(control.feedback(L, 1).poles().real < 0)
    # a gain far too low for the lead: the closed loop is unstable, and says by how much
    low = [[1.0, 50.0, 0.04, 0.2]]
    bad = monje_evaluate_structure("lead_pi", low)
    Lb = (1.0 + 50.0 / s) * (td * s + 1) / (al * td * s + 1) / s**2
    assert np.any(control.feedback(Lb, 1).poles().real > 0)
    assert not bad.stable[0] and bad.violations[0, 0] > 0


@pytest.mark.parametrize(
    "name, rows",
    [
        ("pid", [[1853.4, 1073.7, 0.0413], [900.0, 2.0, 0.05]]),
        ("fopid", [[1853.4, 1.7262, 0.9, 76.55, 1.1], [1853.4, 1.7262, 1.0, 76.55, 1.0]]),
        ("pid2dof", [[1853.4, 1.7262, 76.55, 0.8, 0.5]]),
    ],
)
def test_generic_path_reproduces_the_closed_forms(name, rows):
    st = structures.get_structure(name)
    exact = monje_evaluate_structure(st, rows)
    generic = monje_evaluate_response(st, rows)
    for key in ("phase_margin_deg", "crossover_rad_s", "max_t_db", "max_s_db", "flat_phase_j",
                "gain_margin_db", "delay_margin_s"):  # fmt: skip
        np.testing.assert_allclose(getattr(generic, key), getattr(exact, key), rtol=1e-9)
    np.testing.assert_array_equal(generic.stable, exact.stable)
    np.testing.assert_allclose(generic.violations, exact.violations, rtol=1e-9, atol=1e-12)


def test_plugin_is_evaluated_and_tuned_on_delta_with_default_options(
    lead_pi, short_path_csv, tmp_path
):
    prob = DeltaProblem(controller="lead_pi", waypoints=short_path_csv)
    assert prob.space.names == ("kp", "ki", "td", "alpha")
    X = np.array([ROW, [1200.0, 400.0, 0.05, 0.25]])
    batch = prob.evaluate(X, [prob.default_context()] * 2, np.array([0, 1]))
    assert np.all(np.isfinite(batch.cost)) and not batch.diverged.any()
    ref = monje_evaluate_structure(lead_pi, X)
    np.testing.assert_array_equal(batch.metrics["phase_margin_deg"], ref.phase_margin_deg)
    assert np.all(np.isfinite(batch.metrics["crossover_rad_s"]))

    from pidgym.tuning import RunSpec, run_tuning

    spec = RunSpec("delta-tracking", "de", seed=0, budget=12, config={"pop_size": 6},
                   heldout=0, problem_options={"controller": "lead_pi",
                                               "waypoints": short_path_csv})  # fmt: skip
    run_tuning(spec, tmp_path / "run", progress=False)
    best = json.loads((tmp_path / "run" / "best.json").read_text())
    assert np.isfinite(best["best_cost"]) and best["best_cost"] < 1000.0
    assert len(best["best_x"]) == 4
