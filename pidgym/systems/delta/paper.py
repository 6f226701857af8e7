"""The Delta paper's published numbers (Pak, Kong & Ri, Robotica 2022), kept with the plant.

Gains of eq. 32 and of the paper's ref. [2] controller (Angel & Viola 2018), and the RMS
tracking errors of Tables IV and VI, used by ``pidgym reproduce delta``, the reports and
the tests. Units of the tables: RMS Cartesian error in mm (x, y, z), RMS joint error in
degrees (θ1, θ2, θ3), as established in docs/delta.md.
"""

from __future__ import annotations

import numpy as np

from pidgym.controllers.pid import PIDGains

PAPER_TABLES = {
    # paper Tables IV (nominal) and VI (robustness): RMS Cartesian error (mm) x, y, z and
    # RMS joint error (deg) θ1, θ2, θ3
    ("nominal", "paper"): ((0.539, 0.423, 0.370), (0.095, 0.090, 0.092)),
    ("nominal", "ref2"): ((1.662, 1.388, 1.118), (0.283, 0.268, 0.280)),
    ("robust", "paper"): ((0.518, 0.502, 0.449), (0.225, 0.227, 0.226)),
    ("robust", "ref2"): ((1.739, 1.570, 1.529), (0.344, 0.343, 0.316)),
}

PAPER_STANDARD = {"kp": 1853.4, "ti": 1073.7, "td": 0.0413, "tf": 0.0041}
"""The paper's tuned gains, eq. 32 (standard form, Tf as printed)."""

REF2_PARALLEL = {"kp": 583.42, "ki": 3012.1, "kd": 40.5073, "tf": 0.0069}
"""The ref. [2] controller as printed (parallel form; docs/delta.md, "ref. [2]")."""


def paper_controllers() -> dict[str, PIDGains]:
    """The paper's robust PID (eq. 32) and the ref. [2] controller."""
    p = PAPER_STANDARD
    r = REF2_PARALLEL
    return {
        "paper": PIDGains.standard(p["kp"], p["ti"], p["td"], p["tf"]),
        "ref2": PIDGains.parallel(r["kp"], r["ki"], r["kd"], r["tf"]),
    }


def paper_vector(tf_free: bool) -> np.ndarray:
    """Eq. 32 as a search-space vector ``(kp, ti, td[, tf])``."""
    p = PAPER_STANDARD
    return np.array([p["kp"], p["ti"], p["td"]] + ([p["tf"]] if tf_free else []), dtype=float)
