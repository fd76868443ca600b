"""Ctrl-C that no library swallows: trimesh's optional imports catch BaseException (so a
KeyboardInterrupt while they load is lost and the run goes on), hence datagen loads them, and
opens its GL context, with SIGINT held (`interrupts_deferred`). trimesh also catches
BaseException at run time (centroids, hashes of the per-scene meshes), so a render loop runs
with every Ctrl-C remembered (`interrupts_remembered`) and checks between scenes; the warning
trimesh logs with the KeyboardInterrupt it swallowed (a traceback on stderr) is dropped there."""

import contextlib
import logging
import os
import signal
import sys
import threading

INTERRUPTED_EXIT_CODE = 130


def _exit_at_once(signum, frame):
    sys.stderr.write("interrupted\n")
    sys.stderr.flush()
    os._exit(INTERRUPTED_EXIT_CODE)


_remembered = []                   # the SIGINTs _remembering_handler saw (interrupts_remembered)


def _remembering_handler(signum, frame):
    """Python's default SIGINT handling (KeyboardInterrupt), with the signal remembered."""
    _remembered.append(signum)
    raise KeyboardInterrupt


def _handles_interrupts():
    """True in the main thread while SIGINT raises KeyboardInterrupt (Python's handler or ours)."""
    return (threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) in (signal.default_int_handler, _remembering_handler))


@contextlib.contextmanager
def interrupts_deferred(exit_at_once=False):
    """Run the block with SIGINT held: recorded and raised as KeyboardInterrupt after the block,
    or, with exit_at_once (for a block that writes nothing, such as imports), ending the process
    at once with 'interrupted' and exit 130. Outside the main thread, or where SIGINT does not
    raise KeyboardInterrupt (ignored, or the caller's own handler), the block runs as it is."""
    if not _handles_interrupts():
        yield
        return
    caught = []

    def record(signum, frame):
        caught.append(signum)

    previous = signal.signal(signal.SIGINT, _exit_at_once if exit_at_once else record)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        if previous is _remembering_handler:
            _remembered.extend(caught)
        raise KeyboardInterrupt


class _SwallowedInterruptRecords(logging.Filter):
    """Drops a log record that carries a KeyboardInterrupt (trimesh's 'falling back!' warnings
    with exc_info): the interrupt itself is raised again by raise_if_interrupted."""

    def filter(self, record):
        return not (record.exc_info and isinstance(record.exc_info[1], KeyboardInterrupt))


_SWALLOWING_LOGGERS = ("trimesh",)


@contextlib.contextmanager
def interrupts_remembered():
    """Run the block with SIGINT raising KeyboardInterrupt as usual and remembered, so that
    `raise_if_interrupted()` raises it again where a library swallowed it. Outside the main
    thread, or where SIGINT does not raise KeyboardInterrupt, the block runs as it is."""
    if not _handles_interrupts():
        yield
        return
    _remembered.clear()
    quiet = _SwallowedInterruptRecords()
    for name in _SWALLOWING_LOGGERS:
        logging.getLogger(name).addFilter(quiet)
    previous = signal.signal(signal.SIGINT, _remembering_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _remembered.clear()
        for name in _SWALLOWING_LOGGERS:
            logging.getLogger(name).removeFilter(quiet)


def raise_if_interrupted():
    """KeyboardInterrupt when a Ctrl-C came during the enclosing interrupts_remembered block."""
    if _remembered:
        raise KeyboardInterrupt
