"""The exoskeleton paper's published numbers (Liu et al., IJAM 2024), kept with the plant.

Normal-PID (Ziegler-Nichols) rows of Table III (step) and Table IV (sinusoid) as recovered
from the scan (docs/exoskeleton.md); ``None`` = lost in the scan. Table IV's columns are
probably MAE and RMSE (rad) and an unidentified third metric.
"""

from __future__ import annotations

PAPER_TABLE_III = {
    "shoulder": {"overshoot_pct": 0.0, "rise_time_s": 0.13, "mae_rad": None, "rmse_rad": None},
    "elbow": {"overshoot_pct": 41.0, "rise_time_s": 0.048, "mae_rad": 0.0504, "rmse_rad": 0.1176},
}
PAPER_TABLE_IV = {
    "shoulder": {"mae_rad": None, "rmse_rad": None, "col_c": None},
    "elbow": {"mae_rad": 0.028, "rmse_rad": 0.067, "col_c": 0.90},
}
