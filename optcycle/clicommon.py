"""What every verb of the ``optcycle`` command shares: the exit codes, the one error it raises, reading the
problem with the command line's target, printing text or ``--json``, and the progress on stderr."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from typing import TYPE_CHECKING, Any, Iterator

from . import api
from .api import Problem, ProblemError

if TYPE_CHECKING:
    from .progress import Progress

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_UNVERIFIED, EXIT_NO_CYCLE, EXIT_INTERRUPTED = 0, 1, 2, 3, 4, 130
ON_INTERRUPT: list = []
"""Callables run when the user interrupts (e.g. closing a Dask cluster), after partial files are removed."""


class CliError(Exception):
    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


def load(args: argparse.Namespace) -> Problem:
    problem = api.load_problem(args.problem)
    try:
        return api.with_target(problem, getattr(args, "theta", None), getattr(args, "x", None),
                               getattr(args, "model", None), getattr(args, "open_loop", False))
    except ProblemError as exc:
        raise ProblemError(f"command-line option: {exc}") from None


def emit(args: argparse.Namespace, text: str, data: dict[str, Any]) -> None:
    if args.json:
        print(json.dumps(data, indent=2))
    elif not getattr(args, "quiet", False):
        print(text)


def warn(args: argparse.Namespace, pb: Problem) -> list[str]:
    """The problem's warnings (probable unit mistakes, a starting plate outside the limits), on stderr."""
    found = api.problem_warnings(pb)
    if not getattr(args, "quiet", False):
        for w in found:
            print(f"optcycle: warning: {w}", file=sys.stderr)
    return found


def named_figures(args: argparse.Namespace) -> list[str] | None:
    """The figures named by ``--figures NAME,...`` (None: all); an unknown name is bad input."""
    if args.figures is None:
        return None
    try:
        return list(api.check_figures(n.strip() for n in args.figures.split(",") if n.strip()))
    except ValueError as exc:
        raise CliError(f"{args.verb}: --figures: {exc}", EXIT_INPUT) from None


def executor(args: argparse.Namespace, default: int) -> tuple[int, str | None]:
    """``(workers, scheduler)`` from ``--workers`` (``default`` when not given; 0: in this process) and
    ``--scheduler``: one of them, workers not negative (:class:`ProblemError` otherwise)."""
    if args.workers is not None and args.scheduler is not None:
        raise ProblemError("--workers and --scheduler: give one (--scheduler uses the cluster's own workers)")
    workers = default if args.workers is None else args.workers
    if workers < 0:
        raise ProblemError(f"--workers = {workers}: must be >= 1 (or 0: in this process, no Dask)")
    return workers, args.scheduler


def interactive(args: argparse.Namespace) -> bool:
    """Progress goes to a terminal only, never into --json or --quiet output."""
    return not (args.json or getattr(args, "quiet", False)) and sys.stderr.isatty()


@contextlib.contextmanager
def display(args: argparse.Namespace) -> Iterator["Progress"]:
    """The progress of a long verb on stderr: a live line on a terminal, one line per stage otherwise, nothing
    with ``--quiet``; ended before any error or interrupt line is printed."""
    from .progress import Progress

    mode = "off" if getattr(args, "quiet", False) else "live" if sys.stderr.isatty() else "lines"
    show = Progress(sys.stderr, mode)
    ON_INTERRUPT.insert(0, show.close)
    try:
        yield show
    finally:
        show.close()
        ON_INTERRUPT.remove(show.close)


def progress_line(args: argparse.Namespace, total: int, what: str = "simulating cycle"):
    if total < 10 or not interactive(args):
        return None

    def show(k: int) -> None:
        sys.stderr.write(f"\r  {what} {k}/{total}")
        if k == total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show
