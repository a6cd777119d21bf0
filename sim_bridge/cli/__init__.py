"""The ``disomp`` command.

This module stays light: ``main`` takes Ctrl-C and SIGTERM as an interrupt before it imports
anything heavy, so a signal at any moment after start ends the command with one line and
status 130, never a traceback. While the program imports the commands and what its command
needs, nothing has started and nothing is written, and a stop ends it there and then (a
library that catches every exception as it loads, as pymavlink's mavutil does, would swallow
an interrupt; on a slow machine those imports take seconds). Called with ``argv`` (in another
program's process) it holds the stops over the imports instead. The parser and the
subcommands are in :mod:`.commands`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

__all__ = ["main", "parse_args", "EXAMPLES"]

INTERRUPTED = 130  # the shell's status for a command ended by SIGINT


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _exit_now(signum, frame):
    os.write(2, b"disomp: interrupted\n")
    os._exit(INTERRUPTED)


@contextlib.contextmanager
def ended_at_a_stop():
    """Ctrl-C and SIGTERM end the program at once for the block: for the imports, before
    anything has started or been written."""
    old = {s: signal.signal(s, _exit_now) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def main(argv: list[str] | None = None) -> int:
    """Run one ``disomp`` command line (``sys.argv[1:]`` by default: the program itself); its
    exit status. The program ignores a signal that comes once the command has ended (the
    interpreter is then exiting with the command's status); a caller passing ``argv`` gets
    its own SIGTERM handler back."""
    in_main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, _interrupt) if in_main else None
    try:
        from disomp_mav.pool import stops_held

        program = in_main and argv is None
        hold = ended_at_a_stop if program else stops_held   # see the module docstring
        with hold():
            from .commands import run

        return run(sys.argv[1:] if argv is None else list(argv), hold)
    except KeyboardInterrupt:
        print("disomp: interrupted", file=sys.stderr)
        return INTERRUPTED
    finally:
        if in_main and argv is None:
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        elif in_main:
            signal.signal(signal.SIGTERM, old)


def __getattr__(name: str):
    if name in ("parse_args", "EXAMPLES", "_parser"):
        from . import commands

        return getattr(commands, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
