"""Progress display of long work on stderr, shared by every ``uavtb`` command (``detector`` is the lowest layer).

* ``add_progress_flag(parser)``: the one ``--no-progress`` flag of every long command.
* ``progress_enabled(flag)``: a context in which progress is shown (True) or not (False); work that has no
  ``progress`` argument of its own (e.g. the RTL build reached through ``make_detector("rtl")``) follows it.
* ``progress_bar(total, desc)``: a tqdm bar over ``total`` units (frames by default) on stderr.
* ``timed_step(message, estimate_s)``: a bar over the seconds of one long step whose duration is only estimated
  (e.g. building the verilated core), with the elapsed time, then one line saying how long it took.

In a log (stderr not a terminal) bars redraw every few seconds, not ten times per second.
"""

from __future__ import annotations

import argparse
import contextlib
import contextvars
import sys
import threading
import time
from collections.abc import Iterator

_ENABLED: contextvars.ContextVar[bool] = contextvars.ContextVar("uavtb_progress", default=True)


def add_progress_flag(parser: argparse.ArgumentParser) -> None:
    """Add ``--no-progress`` (``args.no_progress``) to a sub-command's parser."""
    parser.add_argument("--no-progress", action="store_true", help="no progress bar or build messages on stderr")


def progress_shown(enabled: bool | None = None) -> bool:
    """``enabled`` when given, else the setting of the enclosing ``progress_enabled`` (default True)."""
    return _ENABLED.get() if enabled is None else bool(enabled)


@contextlib.contextmanager
def progress_enabled(enabled: bool) -> Iterator[None]:
    """Show progress (True) or not (False) for work in this context that has no ``progress`` argument."""
    token = _ENABLED.set(bool(enabled))
    try:
        yield
    finally:
        _ENABLED.reset(token)


def progress_bar(total: int | float | None, desc: str, *, enabled: bool | None = None, unit: str = "frame",
                 **tqdm_kw):
    """A tqdm bar on stderr (a context manager; ``update(n)`` advances it); disabled where progress is off
    (``enabled``, else the enclosing ``progress_enabled``). Not left on screen when done."""
    from tqdm import tqdm

    # in a log (stderr not a terminal) a redraw every few seconds, not the terminal's ten per second
    mininterval_s = 0.1 if sys.stderr.isatty() else 5.0
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=not progress_shown(enabled),
                leave=False, dynamic_ncols=True, mininterval=mininterval_s, **tqdm_kw)


@contextlib.contextmanager
def timed_step(message: str, estimate_s: float | None, *, enabled: bool | None = None) -> Iterator[None]:
    """Show ``message`` with a bar over ``estimate_s`` seconds (filled up to the estimate; None: no bar) and the
    elapsed time while the body runs, then ``<message>: done in T s`` on stderr. Silent where progress is off."""
    if not progress_shown(enabled):
        yield
        return
    t0 = time.monotonic()
    stop = threading.Event()
    total = None if estimate_s is None else max(1, round(estimate_s))
    with progress_bar(total, message, enabled=True, unit="s",
                      bar_format="{desc}: {bar} {elapsed}" if total else "{desc}: {elapsed}") as bar:
        def tick() -> None:
            while not stop.wait(1.0):
                now = time.monotonic()
                done = round(now - t0) if total is None else min(round(now - t0), total)
                if done > bar.n:
                    bar.update(done - bar.n)  # redraws at tqdm's mininterval
                elif now - bar.last_print_t >= bar.mininterval:
                    bar.refresh()  # past the estimate: the elapsed time still moves

        ticker = threading.Thread(target=tick, name="uavtb-progress", daemon=True)
        ticker.start()
        try:
            yield
        finally:
            stop.set()
            ticker.join()
    print(f"{message}: done in {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)
