"""The ``optcycle`` command: parse, call, print. No physics here; the verbs are in :mod:`.cliinspect` and
:mod:`.clidesign`, what they share in :mod:`.clicommon`.

Exit codes: 0 success; 2 bad input; 3 solved but verification failed; 4 no cycle found or the
solver failed; 1 an internal error (reported in one line; ``--debug`` shows the traceback); 130
interrupted (Ctrl-C: partial files removed, local Dask workers shut down, one line).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import threading
from types import SimpleNamespace
from typing import Any, Sequence

from . import api, clidesign, cliinspect
from .api import ProblemError
from .clicommon import EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, ON_INTERRUPT, CliError, interactive

VERBS = SimpleNamespace(**{k: getattr(m, k) for m in (cliinspect, clidesign) for k in dir(m) if k.startswith("cmd_")})
"""Every verb's function, by its ``cmd_`` name (what :func:`.cliparser.build_parser` binds)."""

# --- parser ----------------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    from . import cliparser
    return cliparser.build_parser(VERBS)


def _negative_values(argv: Sequence[str]) -> list[str]:
    from .cliparser import negative_values
    return negative_values(argv)


def _fail(args: argparse.Namespace, message: str, code: int) -> int:
    """One line on stderr; with ``--json`` also a JSON object on stdout."""
    print(f"optcycle: {message}", file=sys.stderr)
    if getattr(args, "json", False):
        print(json.dumps({"error": message, "exit_code": code}))
    return code


def _dispatch(args: argparse.Namespace) -> int:
    try:
        return args.fn(args)
    except ProblemError as exc:
        return _fail(args, f"error: {exc}", EXIT_INPUT)
    except CliError as exc:
        return _fail(args, f"error: {exc}", exc.code)
    except KeyboardInterrupt:
        return _interrupted(args)
    except Exception as exc:  # one readable line, never a traceback unless asked
        if _INTERRUPTED.is_set():        # the interrupt's own shutdown (e.g. a cancelled Dask future) ended the
            return EXIT_INTERRUPTED      # verb: the main thread prints the one line
        if args.debug:
            raise
        return _fail(args, f"internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)",
                     EXIT_INTERNAL)


def _shutdown_executors() -> None:
    """Close the Dask clusters a verb opened (their worker processes and semaphores), if any was."""
    parallel = sys.modules.get(f"{__package__}.parallel")
    if parallel is not None:
        parallel.shutdown()


_INTERRUPTED = threading.Event()
"""Set once the user interrupted: what the verb's thread raises from then on is the interrupt's doing."""


def _interrupted(args: argparse.Namespace) -> int:
    _INTERRUPTED.set()
    logging.getLogger("distributed").setLevel(logging.CRITICAL)    # leaving: a Dask nanny cancelled in its close

    if interactive(args):               # a progress line may be open (it ends in \r, not \n): leave it whole
        sys.stderr.write("\n")
    api.discard_partial_files()
    for hook in [_shutdown_executors] + list(ON_INTERRUPT):
        try:
            hook()
        except Exception:  # noqa: BLE001 - best effort while leaving
            pass
    return _fail(args, "interrupted", EXIT_INTERRUPTED)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one verb. The verb runs in a worker thread while this thread waits, so that Ctrl-C is seen at
    once even inside a long CasADi or IPOPT call (which do not look at signals): the partial files are
    removed, one line is printed and the exit code is 130 (the console script then leaves at once)."""
    ap = build_parser()
    args = ap.parse_args(_negative_values(list(sys.argv[1:] if argv is None else argv)))
    box: dict[str, Any] = {}
    _INTERRUPTED.clear()

    def work() -> None:
        try:
            box["code"] = _dispatch(args)
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            box["exc"] = exc

    worker = threading.Thread(target=work, name=f"optcycle {args.verb}", daemon=True)
    try:
        worker.start()
        while worker.is_alive():
            worker.join(0.05)
    except KeyboardInterrupt:
        return _interrupted(args)
    if "exc" in box:
        raise box["exc"]
    return box["code"]


def entry() -> None:  # pragma: no cover - the console script
    """``optcycle``: run, flush, and leave without tearing down CasADi's expression graphs one by
    one (that takes a few tenths of a second and serves nobody once the output is written)."""
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
