"""Records, held-out extras and report hooks of the Delta problem.

The mixin :class:`DeltaReports` of :class:`pidgym.systems.delta.problem.DeltaProblem`: the
``pidgym evaluate delta`` record (:func:`pidgym.systems.delta.record.delta_record`), the
held-out summary's additions, the report table columns, the paper's reference gains and the
Bode/|S|/|T| and tracking-error figures.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.problems.batch import EpisodeBatch
from pidgym.systems.delta.episode import gains_from_vectors
from pidgym.systems.delta.paper import paper_vector
from pidgym.systems.delta.record import delta_record

__all__ = ["DeltaReports"]


class DeltaReports:
    """Records and reports of :class:`pidgym.systems.delta.problem.DeltaProblem` (a mixin)."""

    # ---------------------------------------------------------------- records
    def record(self, X: np.ndarray, batch: EpisodeBatch, i: int, seed: int) -> dict[str, Any]:
        """The record of ``pidgym evaluate delta`` (gains in both forms, scenario, frequency
        figures incl. the sampled-data margins, tracking metrics with null reasons)."""
        row = np.atleast_2d(X)[i : i + 1]
        sc = batch.extra["contexts"][i]
        if self.structure is None:
            return delta_record(gains_from_vectors(row), sc, seed, batch, i)
        rec = delta_record(self.gains_dict(row[0]), sc, seed, batch, i, sampled=False)
        rec["controller"] = {"structure": self.structure.name, **self._structure_description()}
        return rec

    def _structure_description(self) -> dict[str, Any]:
        opts = dict(self.options["controller_options"] or {})
        if self.options["tf"] != "eq23":
            opts["tf"] = self.options["tf"]
        return {"options": opts}

    def heldout_extras(self, batch: EpisodeBatch, noise_seeds: np.ndarray) -> dict[str, Any]:
        randomize = self.options["heldout_randomize"]
        out: dict[str, Any] = {
            "kind": "noise seeds + random masses/payload" if randomize else "noise seeds",
            "scenario": self.scenario.name,
            "noise_seeds": np.asarray(noise_seeds).tolist(),
        }
        if len(batch):
            for key in ("rms_joint_deg", "rms_cartesian_mm"):
                v = batch.metrics[key]
                out[f"{key}_median"] = (
                    np.nanmedian(v, axis=0).tolist() if np.isfinite(v).any() else None
                )
        return out

    # ---------------------------------------------------------------- reports
    def record_summary(self, record: Mapping[str, Any]) -> list[tuple[str, Any]]:
        """RMS joint (deg) and Cartesian (mm) errors and the divergence flag."""
        m = (record or {}).get("metrics") or {}
        if "rms_joint_deg" not in m:
            return []
        joint = [None] * 3 if m.get("rms_joint_deg") is None else list(m["rms_joint_deg"])
        cart = [None] * 3 if m.get("rms_cartesian_mm") is None else list(m["rms_cartesian_mm"])
        return [
            ("RMS θ1 (deg)", joint[0]),
            ("θ2", joint[1]),
            ("θ3", joint[2]),
            ("RMS x (mm)", cart[0]),
            ("y", cart[1]),
            ("z", cart[2]),
            ("diverged", record.get("diverged")),
        ]

    def reference_gains(self) -> dict[str, np.ndarray]:
        """The paper's eq. 32 gains (Tf as printed, 0.0041 s, when Tf is searched), written in
        the structure's parameters where it contains the PID (FOPID: λ = μ = 1)."""
        free = self.options["tf"] == "free"
        if self.structure is None:
            return {"paper eq. 32": paper_vector(free)}
        p = paper_vector(True)
        kp, ki, kd, tf = p[0], p[0] / p[1], p[0] * p[2], p[3]
        by_name = {"kp": kp, "ki": ki, "kd": kd, "ti": p[1], "td": p[2], "tf": tf}
        by_name.update(lam=1.0, mu=1.0, b=1.0, c=1.0)
        names = self.space.names
        if not set(names) <= set(by_name):
            return {}
        return {"paper eq. 32": np.array([by_name[n] for n in names], dtype=float)}

    def figures(
        self, gains: Mapping[str, np.ndarray], out_dir: Path, prefix: str = ""
    ) -> dict[str, Path]:
        """Bode/|S|/|T| figures and the joint tracking errors (noise seed 0) of each gain set."""
        from pidgym.systems.delta.episode import joint_errors_deg
        from pidgym.systems.delta.frequency_plots import plot_frequency_figures
        from pidgym.systems.delta.plots import plot_tracking_errors

        labels = list(gains)
        X = np.stack([np.asarray(gains[k], dtype=float) for k in labels])
        figs: dict[str, Path] = {}
        if self.structure is None:
            ctrls = {k: gains_from_vectors(X[i : i + 1]) for i, k in enumerate(labels)}
            figs.update(plot_frequency_figures(ctrls, out_dir, self.spec, prefix=prefix))
        n = len(labels)
        batch = self._simulate(X, [self.scenario] * n, np.zeros(n, dtype=int), None, True)
        ((_, run),) = batch.extra["runs"]
        ej = joint_errors_deg(run)
        figs["tracking"] = plot_tracking_errors(
            run.reference.t,
            {k: ej[i] for i, k in enumerate(labels)},
            Path(out_dir) / f"{prefix}joint_errors.png",
            kind="joint",
            title=f"Joint tracking error of the best gains, {self.scenario.name} scenario, "
            "noise seed 0",
        )
        return figs
