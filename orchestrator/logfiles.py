"""Log files of a run or a probe: file handlers attached to loggers for a while."""
from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from pathlib import Path

__all__ = ["LOG_FORMAT", "file_handler", "log_handlers"]

LOG_FORMAT = "%(asctime)s %(levelname)-8s %(name)s: %(message)s"


@contextlib.contextmanager
def log_handlers(pairs: list[tuple[logging.Logger, logging.Handler]],
                 isolate: bool = False) -> Iterator[None]:
    """Attach each ``(logger, handler)`` for the duration; ``isolate``: the loggers do not
    propagate to their parents meanwhile. Handlers are removed and closed afterwards."""
    propagate = {logger: logger.propagate for logger, _ in pairs}
    for logger, handler in pairs:
        logger.addHandler(handler)
        if isolate:
            logger.propagate = False
    try:
        yield
    finally:
        for logger, handler in pairs:
            logger.removeHandler(handler)
            handler.close()
        for logger, value in propagate.items():
            logger.propagate = value


def file_handler(path: Path) -> logging.Handler:
    """A DEBUG-level UTF-8 file handler in the log files' format."""
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setFormatter(logging.Formatter(LOG_FORMAT))
    handler.setLevel(logging.DEBUG)
    return handler
