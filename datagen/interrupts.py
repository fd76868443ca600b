"""Ctrl-C that no library swallows: trimesh's optional imports catch BaseException (so a
KeyboardInterrupt while they load is lost and the run goes on), hence datagen loads them, and
opens its GL context, with SIGINT held (`interrupts_deferred`)."""

import contextlib
import os
import signal
import sys
import threading

INTERRUPTED_EXIT_CODE = 130


def _exit_at_once(signum, frame):
    sys.stderr.write("interrupted\n")
    sys.stderr.flush()
    os._exit(INTERRUPTED_EXIT_CODE)


@contextlib.contextmanager
def interrupts_deferred(exit_at_once=False):
    """Run the block with SIGINT held: recorded and raised as KeyboardInterrupt after the block,
    or, with exit_at_once (for a block that writes nothing, such as imports), ending the process
    at once with 'interrupted' and exit 130. Outside the main thread, or where SIGINT is not
    Python's default handler (ignored, or the caller's own), the block runs as it is."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield
        return
    caught = []

    def record(signum, frame):
        caught.append(signum)

    signal.signal(signal.SIGINT, _exit_at_once if exit_at_once else record)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if caught:
        raise KeyboardInterrupt
