"""The one progress bar (tqdm) and the logging set-up of the command line.

Library modules never print: they log through ``logging.getLogger(__name__)`` and show progress through
:func:`bar` or :func:`task`. Bars go to stderr and draw only on a terminal (tqdm's ``disable=None``), so
pipes, CI logs and tests see the log lines alone. :func:`configure_logging` (called by ``vbct.cli.main``)
routes log records through ``tqdm.write`` so that a message never tears a bar in half.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

from tqdm import tqdm

T = TypeVar("T")
LOG_LEVEL_ENV = "VBCT_LOG"  # DEBUG, INFO (default), WARNING, ERROR


def bar(iterable: Iterable[T] | None = None, total: int | None = None, desc: str = "", unit: str = "it",
        leave: bool = False) -> tqdm:
    """A progress bar over ``iterable`` (or one advanced by ``update``): loads, builds, references, sweeps."""
    return tqdm(iterable, total=total, desc=desc, unit=unit, leave=leave, file=sys.stderr, disable=None,
                dynamic_ncols=True)


@contextmanager
def task(desc: str) -> Iterator[tqdm]:
    """One step that cannot report its own progress (a mesh load, a structure build): a bar of one item that
    shows the elapsed time while it runs."""
    with bar(total=1, desc=desc) as b:
        yield b
        b.update(1)


class _Formatter(logging.Formatter):
    """One line per record: ``vbct: message``, ``vbct: warning: message`` (multi-line messages joined)."""

    def format(self, record: logging.LogRecord) -> str:
        level = "" if record.levelno < logging.WARNING else f"{record.levelname.lower()}: "
        text = " | ".join(ln.strip() for ln in record.getMessage().splitlines() if ln.strip())
        return f"vbct: {level}{text}"


class _TqdmHandler(logging.Handler):
    def emit(self, record: logging.LogRecord) -> None:
        try:
            tqdm.write(self.format(record), file=sys.stderr)
        except Exception:
            self.handleError(record)


def configure_logging(level: str | int | None = None) -> None:
    """``vbct: message`` (``vbct: warning: message``) lines on stderr for the vbct loggers; other libraries'
    warnings pass as usual."""
    name = level if level is not None else os.environ.get(LOG_LEVEL_ENV, "INFO")
    resolved: Any = logging.getLevelName(name.upper()) if isinstance(name, str) else name
    if not isinstance(resolved, int):
        resolved = logging.INFO
    logger = logging.getLogger("vbct")
    for h in list(logger.handlers):
        if isinstance(h, _TqdmHandler):
            logger.removeHandler(h)
    handler = _TqdmHandler()
    handler.setFormatter(_Formatter())
    logger.addHandler(handler)
    logger.setLevel(resolved)
    logger.propagate = False


def _level(level: str | int | None) -> int:
    name = level if level is not None else os.environ.get(LOG_LEVEL_ENV, "INFO")
    resolved: Any = logging.getLevelName(name.upper()) if isinstance(name, str) else name
    return resolved if isinstance(resolved, int) else logging.INFO


@contextmanager
def cli_logging(level: str | int | None = None) -> Iterator[None]:
    """While a command runs: the vbct loggers and Python warnings as one line each on stderr (through
    ``tqdm.write``); afterwards the logging state is as it was (``vbct.cli.main`` is also called in-process)."""
    handler = _TqdmHandler()
    handler.setFormatter(_Formatter())
    loggers = [logging.getLogger("vbct"), logging.getLogger("py.warnings")]
    saved = [(lg, lg.level, lg.propagate) for lg in loggers]
    logging.captureWarnings(True)
    for lg in loggers:
        lg.addHandler(handler)
        lg.setLevel(_level(level))
        lg.propagate = False
    try:
        yield
    finally:
        logging.captureWarnings(False)
        for lg, old_level, propagate in saved:
            lg.removeHandler(handler)
            lg.setLevel(old_level)
            lg.propagate = propagate
