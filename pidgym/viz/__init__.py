"""Plots (matplotlib, Agg canvas; every function saves a PNG and returns its path).

:mod:`pidgym.viz.frequency_plots`: Bode diagram of the loop with PM and crossover annotated,
|T| and |S| against the Monje specifications (paper Figs. 6-8), several controllers overlaid.
"""

from pidgym.viz.frequency_plots import (
    plot_frequency_figures,
    plot_loop_bode,
    plot_sensitivity,
)

__all__ = ["plot_frequency_figures", "plot_loop_bode", "plot_sensitivity"]
