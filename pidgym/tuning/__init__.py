"""Tuning problems, single runs, campaigns, records and reports (``pidgym tune/campaign/report``).

Problems pair a plant with a gain space and one batched objective
(:mod:`pidgym.tuning.problems`); :func:`run_tuning` runs one problem × optimiser × seed
(:mod:`pidgym.tuning.runner`); campaigns run the cross product on an executor
(:mod:`pidgym.tuning.campaign`, :mod:`pidgym.tuning.executors`) and append records
(:mod:`pidgym.tuning.records`); :mod:`pidgym.tuning.report` turns them into a report with
statistics (:mod:`pidgym.tuning.stats`).
"""

from pidgym.tuning.campaign import CampaignSpec, run_campaign, run_paper_tuning
from pidgym.tuning.problems import (
    TuningProblem,
    available_problems,
    make_problem,
    register_problem,
)
from pidgym.tuning.runner import RunSpec, run_tuning, seed_sequences, tuning_noise_seed

__all__ = [
    "CampaignSpec",
    "RunSpec",
    "TuningProblem",
    "available_problems",
    "make_problem",
    "register_problem",
    "run_campaign",
    "run_paper_tuning",
    "run_tuning",
    "seed_sequences",
    "tuning_noise_seed",
]
