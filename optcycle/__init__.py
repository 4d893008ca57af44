"""optcycle: design stable periodic motions of an active plate that rolls, tosses and catches a
passive disk, as a CasADi / IPOPT nonlinear program, and verify them by independent simulation.

The public API (degrees where a name says ``_deg``, SI otherwise)::

    import optcycle
    problem = optcycle.load_problem()                 # the shipped paper problem (or a path, or a dict)
    result = optcycle.design(problem, theta_deg=10)   # a verified cycle (optcycle.Result)
    optcycle.plot(result, "out/")                     # the figures
    rmap = optcycle.range_map(problem, "-60:60:1", "accel=100,200,400", workers=2, out="range/")
"""

from __future__ import annotations

__version__ = "0.2.0"

_API = ("analyze", "build_gallery", "check_figures", "default_problem_path", "design", "discard_partial_files", "export",
        "json_schema", "limit_sweep", "load_problem", "load_range", "load_result", "monte_carlo_mapper", "plot", "plot_robustness",
        "plot_simulation", "problem_warnings", "range_chains", "result_data", "result_warnings", "range_map", "robustness",
        "save_robustness", "simulate",
        "parse_target", "startup", "theta_grid", "transition", "transition_summary", "unreachable_modes", "verify",
        "with_target", "write_transition")
_TYPES = {"Problem": "problem", "ProblemError": "problem", "Result": "result", "ResultError": "result",
          "DesignError": "optimize.homotopy", "RangeMap": "ranges",
          "RangeError": "ranges"}


def __getattr__(name: str):
    """Import on first use, so that ``import optcycle`` stays fast and a verb loads only what it needs."""
    import importlib

    if name in _API:
        return getattr(importlib.import_module(".api", __name__), name)
    if name in _TYPES:
        return getattr(importlib.import_module(f".{_TYPES[name]}", __name__), name)
    raise AttributeError(f"module 'optcycle' has no attribute {name!r}")


__all__ = list(_API) + list(_TYPES)
