"""What a long command shows while it works: the stage it is in, IPOPT's iterations and the Monte-Carlo's runs
counted, and an estimate of what remains where one can be made.

On a terminal one live line per stage (rewritten in place, ticking once a second while a stage reports nothing);
elsewhere (stderr into a file or a pipe) one line at the start of each stage with the elapsed time; ``--quiet``
nothing. :class:`Progress` is the display; the IPOPT iterations come from CasADi's documented ``nlpsol`` option
``iteration_callback`` (a ``casadi.Callback`` called once per iteration), attached only while a listener is
installed (:func:`listening`, :func:`ipopt_options`): an NLP built without one is built exactly as before, and no
callback is ever stored on an object a worker receives.
"""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Literal, TextIO

Mode = Literal["live", "lines", "off"]


# --- text ---------------------------------------------------------------------------------------------

def duration_text(seconds: float) -> str:
    """``"< 1 s"``, ``"42 s"``, ``"2 min 05 s"``, ``"1 h 03 min"``."""
    s = max(0.0, float(seconds))
    if s < 1:
        return "< 1 s"
    if s < 60:
        return f"{s:.0f} s"
    m, s = divmod(int(round(s)), 60)
    if m < 60:
        return f"{m} min {s:02d} s"
    h, m = divmod(m, 60)
    return f"{h} h {m:02d} min"


def eta_text(done: int, total: int, elapsed: float) -> str:
    """What remains of ``total`` items after ``done`` took ``elapsed`` seconds, at the same pace; ``""`` when it
    cannot be estimated (nothing done yet) or nothing remains."""
    if done <= 0 or total <= done or elapsed <= 0:
        return ""
    left = elapsed / done * (total - done)
    return "under 1 s left" if left < 1 else f"about {duration_text(left)} left"


def stage_line(elapsed: float, text: str) -> str:
    """The line that starts a stage when stderr is not a terminal."""
    return f"optcycle: [{elapsed:7.1f} s] {text}"


def live_line(elapsed: float, text: str, detail: str = "") -> str:
    """The live line of a stage on a terminal."""
    return f"  [{elapsed:7.1f} s] {text}" + (f": {detail}" if detail else "")


# --- the display -------------------------------------------------------------------------------------

class Progress:
    """Stages, counts and IPOPT iterations of one command, shown on ``stream`` (``mode``: ``live`` on a terminal,
    ``lines`` one line per stage, ``off`` nothing). Safe to call from the command's worker thread while a ticker
    thread refreshes the live line."""

    def __init__(self, stream: TextIO, mode: Mode, clock: Callable[[], float] = time.monotonic,
                 interval: float = 0.2, tick: float = 1.0) -> None:
        self.stream, self.mode, self.clock = stream, mode, clock
        self.interval, self.tick = interval, tick
        self.t0 = clock()
        self.text = ""                      # the stage
        self.detail = ""                    # the latest step inside it (a homotopy step, say)
        self.count: tuple[int, int, str] | None = None
        self.t_stage = self.t0
        self.t_count = self.t0              # when the stage's counting began
        self.iterations = 0                 # IPOPT iterations in the stage
        self.total_iterations = 0
        self._shown = 0.0
        self._open = False                  # a live line is on the screen, not yet ended
        self._closed = False
        self._reported = 0                  # IPOPT iterations the last stage line gave
        self._lock = threading.RLock()
        self._ticker: threading.Thread | None = None
        self._stop = threading.Event()

    # events
    def stage(self, text: str) -> None:
        """A new stage begins."""
        with self._lock:
            if self._closed:
                return
            now = self.clock()
            if self.mode == "live" and self._open:
                self._render(now, f"took {duration_text(now - self.t_stage)}")
                self.stream.write("\n")
                self._open = False
            self.text, self.detail, self.count = text, "", None
            self.t_stage = self.t_count = now
            self.iterations = 0
            if self.mode == "lines":
                new = self.total_iterations != self._reported
                so_far = f" ({self.total_iterations} IPOPT iterations so far)" if new else ""
                self._reported = self.total_iterations
                self.stream.write(stage_line(now - self.t0, text) + so_far + "\n")
                self.stream.flush()
            elif self.mode == "live":
                self._render(now)
                self._start_ticker()

    def say(self, message: str) -> None:
        """A message of the designer: a new stage, or a step of the current one when it is of the same kind
        (``homotopy: theta 3 deg`` after ``homotopy: theta 2 deg``)."""
        message = message.removesuffix(" ...")
        kind = message.split(":", 1)[0]
        if self.text and kind != message and self.text.split(":", 1)[0] == kind:
            with self._lock:
                if self._closed:
                    return
                self.detail = message.split(":", 1)[1].strip()
                self._maybe_render()
            return
        self.stage(message)

    def counted(self, done: int, total: int, what: str) -> None:
        """``done`` of ``total`` items (Monte-Carlo runs, verified cycles) of the current stage."""
        with self._lock:
            if self._closed:
                return
            if self.count is None:
                self.t_count = self.clock() if done == 0 else self.t_stage
            self.count = (done, total, what)
            self._maybe_render(force=done >= total)

    def iteration(self) -> None:
        """One IPOPT iteration."""
        with self._lock:
            if self._closed:
                return
            self.iterations += 1
            self.total_iterations += 1
            self._maybe_render()

    def close(self, text: str | None = None) -> None:
        """End the display (and, given ``text``, say it as the last stage)."""
        self._stop.set()
        with self._lock:
            if self._closed:
                return
            if text is not None:
                self._reported = self.total_iterations
                self.stage(text + (f" ({self.total_iterations} IPOPT iterations in all)" if self.total_iterations
                                   else ""))
            if self.mode == "live" and self._open:
                self._render(self.clock())
                self.stream.write("\n")
                self.stream.flush()
                self._open = False
            self._closed = True
        if self._ticker is not None and self._ticker is not threading.current_thread():
            self._ticker.join(timeout=2 * self.tick)

    # text
    def status(self, now: float | None = None) -> str:
        """The current stage's detail: IPOPT iterations, counts and the estimate of what remains."""
        now = self.clock() if now is None else now
        parts = []
        if self.detail:
            parts.append(self.detail)
        if self.iterations:
            parts.append(f"IPOPT iteration {self.iterations}")
        if self.count is not None:
            done, total, what = self.count
            parts.append(f"{what} {done}/{total}")
            eta = eta_text(done, total, now - self.t_count)
            if eta:
                parts.append(eta)
        return ", ".join(parts)

    def _maybe_render(self, force: bool = False) -> None:
        if self.mode != "live":
            return
        now = self.clock()
        if force or now - self._shown >= self.interval:
            self._render(now)

    def _render(self, now: float, end: str = "") -> None:
        import shutil

        width = shutil.get_terminal_size().columns - 1          # a wrapped line cannot be rewritten in place
        status = ", ".join(t for t in (self.status(now), end) if t)
        self.stream.write("\r" + live_line(now - self.t0, self.text, status)[:width] + "\033[K")
        self.stream.flush()
        self._shown, self._open = now, True

    def _start_ticker(self) -> None:
        if self._ticker is not None or self.tick <= 0:
            return

        def run() -> None:
            while not self._stop.wait(self.tick):
                with self._lock:
                    if self._open:
                        self._render(self.clock())

        self._ticker = threading.Thread(target=run, name="optcycle progress", daemon=True)
        self._ticker.start()


# --- IPOPT's iterations ----------------------------------------------------------------------------

_LISTENER: list[Callable[[], None]] = []
_CALLBACK: list[Any] = []


def _callback() -> Any:
    """The one process-wide ``iteration_callback``: it takes the objective only (every other output of the
    solver declared empty, which CasADi skips), so it fits every NLP, and calls the installed listener."""
    if not _CALLBACK:
        import casadi as ca

        class Iterations(ca.Callback):
            def __init__(self) -> None:
                ca.Callback.__init__(self)
                self.construct("optcycle_iterations", {})

            def get_n_in(self) -> int:
                return ca.nlpsol_n_out()

            def get_n_out(self) -> int:
                return 1

            def get_name_in(self, i: int) -> str:
                return ca.nlpsol_out(i)

            def get_name_out(self, i: int) -> str:
                return "ret"

            def get_sparsity_in(self, i: int) -> Any:
                return ca.Sparsity.dense(1, 1) if ca.nlpsol_out(i) == "f" else ca.Sparsity(0, 0)

            def eval(self, arg: Any) -> list[int]:
                for fn in _LISTENER:
                    fn()
                return [0]                   # 0: go on

        _CALLBACK.append(Iterations())
    return _CALLBACK[0]


def ipopt_options() -> dict[str, Any]:
    """The ``nlpsol`` options that report IPOPT's iterations to the installed listener; none without one."""
    if not _LISTENER:
        return {}
    return {"iteration_callback": _callback(), "iteration_callback_ignore_errors": True}


@contextmanager
def listening(fn: Callable[[], None]) -> Iterator[None]:
    """Call ``fn`` at every IPOPT iteration of the NLPs built inside the block."""
    _LISTENER.append(fn)
    try:
        yield
    finally:
        _LISTENER.remove(fn)


__all__ = ["Progress", "duration_text", "eta_text", "ipopt_options", "listening", "live_line", "stage_line"]
