"""Worker processes leave Ctrl-C to the main process, which closes them on its way out.

A terminal's Ctrl-C sends SIGINT to the whole foreground process group, the env and evaluation workers included. A
worker that takes it quits at once (SB3's env worker leaves its loop), so the main process, closing its envs as the
interrupt unwinds, finds the pipes closed: a second traceback instead of ``toolkit: interrupted``, exit 1 instead of
130. The workers started through this module ignore SIGINT from their first instruction: the disposition is set
in the parent while they are forked or exec'd, the one way it reaches a new process (a handler does not survive
exec). The main process alone handles the interrupt and closes them.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


@contextlib.contextmanager
def sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT in this process for the block, so the processes it starts inherit the disposition.

    Keep the block to the processes' start (milliseconds): a Ctrl-C inside it is lost. Outside the main thread,
    which alone may set handlers, it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler if previous is None else previous)


def start_forkserver() -> None:
    """Start multiprocessing's fork server ignoring SIGINT, so that every worker it forks (SB3's
    ``SubprocVecEnv`` starts its env workers from it) ignores it too. Nothing when it runs already: call it before
    any other use of the fork server in the process (a server started without it forks workers that take SIGINT)."""
    from multiprocessing import forkserver

    with sigint_ignored():
        forkserver.ensure_running()
