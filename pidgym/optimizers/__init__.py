"""Optimisers: one ask/tell interface over a bounded box (knows nothing about robots).

Three lines run any registered optimiser on any batched fitness::

    from pidgym.optimizers import SearchSpace, minimize
    space = SearchSpace(lower=[0, 0, 0], upper=[10, 10, 10])
    res = minimize(lambda X: ((X - 3) ** 2).sum(axis=1), space, "ibas", budget=300)

Built-in algorithms (``available_optimizers()``): ``pso``, ``de``, ``psode``, ``ga``, ``bas``,
``ibas`` and the multi-objective ``nsga2`` and ``smsemoa`` (fitness ``(n, m)``; the result
carries the Pareto archive ``pareto_x``/``pareto_f``; :func:`hypervolume`, and
:func:`weighted_sum`/:func:`epsilon_constraint` for single-objective optimisers).
Third-party optimisers register with :func:`register_optimizer` or an entry point in
the group ``pidgym.optimizers`` (see :mod:`pidgym.optimizers.registry` and
``docs/optimizers.md``). This package imports nothing from the robot layers.
"""

from pidgym.optimizers.base import (
    Optimizer,
    OptimizerConfig,
    UnknownOptionError,
)
from pidgym.optimizers.hypervolume import hypervolume
from pidgym.optimizers.registry import (
    available_optimizers,
    get_optimizer_class,
    load_optimizer,
    make_optimizer,
    register_optimizer,
    unregister_optimizer,
)
from pidgym.optimizers.result import OptimizeResult
from pidgym.optimizers.scalarize import epsilon_constraint, weighted_sum
from pidgym.optimizers.space import SearchSpace, repair_unit

# built-in algorithms register themselves on import
from pidgym.optimizers.pso import PSO, PSOConfig  # noqa: E402  isort: skip
from pidgym.optimizers.de import DE, DEConfig  # noqa: E402  isort: skip
from pidgym.optimizers.psode import PSODE, PSODEConfig  # noqa: E402  isort: skip
from pidgym.optimizers.ga import GA, GAConfig  # noqa: E402  isort: skip
from pidgym.optimizers.bas import BAS, BASConfig  # noqa: E402  isort: skip
from pidgym.optimizers.ibas import IBAS, IBASConfig  # noqa: E402  isort: skip
from pidgym.optimizers.nsga2 import NSGA2, NSGA2Config  # noqa: E402  isort: skip
from pidgym.optimizers.smsemoa import SMSEMOA, SMSEMOAConfig  # noqa: E402  isort: skip
from pidgym.optimizers.minimize import minimize  # noqa: E402  isort: skip

__all__ = [
    "BAS",
    "BASConfig",
    "DE",
    "DEConfig",
    "GA",
    "GAConfig",
    "IBAS",
    "IBASConfig",
    "NSGA2",
    "NSGA2Config",
    "OptimizeResult",
    "Optimizer",
    "OptimizerConfig",
    "PSO",
    "PSOConfig",
    "PSODE",
    "PSODEConfig",
    "SMSEMOA",
    "SMSEMOAConfig",
    "SearchSpace",
    "UnknownOptionError",
    "available_optimizers",
    "epsilon_constraint",
    "hypervolume",
    "get_optimizer_class",
    "load_optimizer",
    "make_optimizer",
    "minimize",
    "register_optimizer",
    "repair_unit",
    "unregister_optimizer",
    "weighted_sum",
]
