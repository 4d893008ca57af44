"""Measuring helpers of bench_design.py: formatting, timers, CPU use of other processes, versions."""

from __future__ import annotations

import os
import platform
import resource
import subprocess
import time
from pathlib import Path

import numpy as np

import optcycle

REPO = Path(__file__).resolve().parents[1]


# --- small helpers ---------------------------------------------------------------------------

def ms(t: float) -> str:
    return f"{t * 1e3:.1f} ms"


def sec(t: float) -> str:
    return f"{t:.3f} s"


def load() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} / {b:.2f} / {c:.2f} (1 / 5 / 15 min)"


def cpu_busy(seconds: float = 1.0) -> str:
    """How busy the cores are while this benchmark sleeps (other processes; hypervisor steal)."""
    def snap():
        with open("/proc/stat") as fh:
            v = [int(x) for x in fh.readline().split()[1:9]]
        return sum(v), v[3] + v[4], v[7] if len(v) > 7 else 0
    try:
        c0 = time.process_time()
        t0, i0, s0 = snap()
        time.sleep(seconds)
        t1, i1, s1 = snap()
        own = (time.process_time() - c0) / seconds
    except (OSError, ValueError, IndexError):
        return "CPU use by other processes: unknown (no /proc/stat)"
    tot = max(t1 - t0, 1)
    busy, steal = 1 - (i1 - i0) / tot, (s1 - s0) / tot
    n = os.cpu_count() or 1
    others = max(busy - own / n, 0.0)
    return (f"CPU use while the benchmark sleeps {seconds:g} s: {busy:.0%} of {n} cores busy, of which this "
            f"process's threads {own / n:.0%} (steal {steal:.0%})"
            + ("  <- other processes are running: wall times are inflated" if others > 0.15 else ""))


def _busy_jiffies() -> int | None:
    try:
        with open("/proc/stat") as fh:
            v = [int(x) for x in fh.readline().split()[1:9]]
        return sum(v) - v[3] - v[4]                  # all but idle and iowait
    except (OSError, ValueError):
        return None


class Others:
    """CPU used by other processes during a block: all busy CPU time minus this process's and its children's."""

    def __enter__(self) -> "Others":
        self.j0, self.w0 = _busy_jiffies(), time.perf_counter()
        self.c0 = time.process_time() + children_cpu()
        return self

    def __exit__(self, *exc) -> None:
        j1, wall = _busy_jiffies(), time.perf_counter() - self.w0
        own = time.process_time() + children_cpu() - self.c0
        if self.j0 is None or j1 is None or wall <= 0:
            self.cores = None
        else:
            self.cores = max((j1 - self.j0) / os.sysconf("SC_CLK_TCK") - own, 0.0) / wall

    def line(self) -> str:
        if self.cores is None:
            return "  (CPU use of other processes: unknown)"
        n = os.cpu_count() or 1
        warn = "  <- contended: wall times inflated" if self.cores > 0.15 else ""
        return f"  other processes used {self.cores:.2f} of {n} cores on average during this part{warn}"


def children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


class Timer:
    """Wall and CPU time (all threads of this process) of a block."""

    def __enter__(self) -> "Timer":
        self.w0, self.c0 = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc) -> None:
        self.wall = time.perf_counter() - self.w0
        self.cpu = time.process_time() - self.c0


EVAL_NAMES = {"hess_l": "Hessian of the Lagrangian", "jac_g": "constraint Jacobian", "g": "constraints",
              "grad_f": "objective gradient", "f": "objective"}


def eval_split(evals: dict, wall: float) -> str:
    """IPOPT's wall time split into CasADi's function evaluations and the rest (IPOPT itself, MUMPS)."""
    parts = sorted(evals.items(), key=lambda kv: -kv[1][0])
    spent = sum(t for t, _ in evals.values())
    return ", ".join(f"{EVAL_NAMES.get(k, k)} {ms(t)} ({n} calls)" for k, (t, n) in parts if t >= 1e-3) + \
        f", IPOPT + linear solver {ms(max(wall - spent, 0.0))}"


def solver_evals(solver) -> dict:
    st = solver.stats()
    return {k[len("t_wall_nlp_"):]: [float(v), int(st.get("n_call_nlp_" + k[len("t_wall_nlp_"):], 0))]
            for k, v in st.items() if k.startswith("t_wall_nlp_") and v}


def header(title: str) -> None:
    print()
    print(title)
    print("-" * len(title))


def git_state() -> str:
    try:
        head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
        return head + (" + uncommitted changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def install_state() -> str:
    """Where optcycle is imported from, and whether that is this repository's working tree."""
    pkg = Path(list(optcycle.__path__)[0]).resolve()
    src = REPO / "optcycle"
    if pkg == src.resolve():
        return f"{pkg} (this working tree, editable install)"
    if not src.is_dir():
        return str(pkg)
    differ = [str(f.relative_to(src)) for f in sorted(src.rglob("*.py"))
              if not (pkg / f.relative_to(src)).is_file() or (pkg / f.relative_to(src)).read_bytes() != f.read_bytes()]
    if differ:
        return (f"{pkg}: an installed copy that DIFFERS from the working tree {src} in {len(differ)} files "
                f"({', '.join(differ[:4])}{', ...' if len(differ) > 4 else ''}): the benchmark measures the copy")
    return f"{pkg} (an installed copy, identical to the working tree {src})"


def versions() -> str:
    import casadi
    import scipy
    return (f"python {platform.python_version()}, casadi {casadi.__version__}, numpy {np.__version__}, "
            f"scipy {scipy.__version__}")


# --- part 1: cold design, whole process --------------------------------------------------------
