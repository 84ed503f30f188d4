"""shearcell: granular shear cells from a short scene to LAMMPS runs and their micromechanics.

In a notebook: ``shearcell.open_results(folder)`` (a sweep's results folder) and
``shearcell.open_run(folder)`` (one run) give the results as pandas DataFrames
(:mod:`shearcell.analysis.results_api`; docs/api.md).
"""
__version__ = "0.1.0"

__all__ = ["open_results", "open_run"]


def __getattr__(name):     # imported on first use: the command line does not load pandas
    if name in __all__:
        from .analysis import results_api
        return getattr(results_api, name)
    raise AttributeError(f"module 'shearcell' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *__all__])
