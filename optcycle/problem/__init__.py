"""The problem file: schema (:mod:`.schema`) and loading with one-line errors (:mod:`.load`)."""

from .load import default_problem_path, load_problem, parse_problem, problem_from_dict, problems_dir
from .schema import (STATE_NAMES, STATE_UNITS, DesignSpec, DiscretisationSpec, FeedbackSpec, IntegralSpec, LimitsSpec,
                     MonteCarloSpec, ObjectSpec, PhaseGrid, Problem, ProblemError, ScalesSpec, SimulationSpec, StageSpec,
                     StateSpec, TargetSpec, UncertaintySpec)

__all__ = ["DesignSpec", "DiscretisationSpec", "FeedbackSpec", "IntegralSpec", "LimitsSpec", "MonteCarloSpec",
           "ObjectSpec", "PhaseGrid", "Problem", "StageSpec", "UncertaintySpec",
           "ProblemError", "STATE_NAMES", "STATE_UNITS", "ScalesSpec", "SimulationSpec", "StateSpec", "TargetSpec",
           "default_problem_path", "load_problem", "parse_problem", "problem_from_dict", "problems_dir"]
