"""Ctrl-C that no library swallows: a KeyboardInterrupt raised inside library code can be lost
there (trimesh catches BaseException around its optional imports and at run time, in vertex
normals, centroids and hashes; `except` blocks in pyglet and freetype; an exception in a
`__del__` or a weakref callback, e.g. pyrender's Platform.__del__, is printed as 'Exception
ignored' and dropped), so datagen never lets one be raised there: it loads those modules, opens
its GL context and renders with SIGINT held (`interrupts_deferred`: a whole render, from its
settings to the last scene; an import's module-lock callback is a finalizer too), and raises the
Ctrl-C itself at the points where its own code can stop (`raise_if_interrupted`: between the
views and scenes of a render) and at the end of the block; a wait on worker processes takes it
at once (`interrupts_raised`)."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator
from types import FrameType

INTERRUPTED_EXIT_CODE = 130


def _exit_at_once(signum: int, frame: FrameType | None) -> None:
    sys.stderr.write("interrupted\n")
    sys.stderr.flush()
    os._exit(INTERRUPTED_EXIT_CODE)


_held: list[int] = []              # the SIGINTs _hold recorded and no one has raised yet


def _hold(signum: int, frame: FrameType | None) -> None:
    """SIGINT handler of an interrupts_deferred block: record the Ctrl-C, raise nothing here
    (wherever the main thread happens to be: inside trimesh, a finalizer)."""
    _held.append(signum)


def _handles_interrupts() -> bool:
    """True in the main thread while SIGINT raises KeyboardInterrupt (Python's handler, or ours,
    which raises it at the block's checkpoints)."""
    return (threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) in (signal.default_int_handler, _hold))


@contextlib.contextmanager
def interrupts_deferred(exit_at_once: bool = False) -> Iterator[None]:
    """Run the block with SIGINT held: recorded, and raised as KeyboardInterrupt by the first
    `raise_if_interrupted()` inside the block, else after the block; or, with exit_at_once (for
    a block that writes nothing, such as imports), ending the process at once with 'interrupted'
    and exit 130. Blocks nest (an inner one raises what the outer one held too). Outside the main
    thread, or where SIGINT does not raise KeyboardInterrupt (ignored, or the caller's own
    handler), the block runs as it is."""
    if not _handles_interrupts():
        yield
        return
    previous = signal.signal(signal.SIGINT, _exit_at_once if exit_at_once else _hold)
    if previous is not _hold:
        _held.clear()                  # the outermost block: nothing held before it counts
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    raise_if_interrupted()


@contextlib.contextmanager
def interrupts_raised() -> Iterator[None]:
    """Inside an interrupts_deferred block: run this block with Python's own handler (SIGINT
    raises KeyboardInterrupt at once: for a wait that runs no library code, e.g. on worker
    processes), a Ctrl-C held before it raised first; the hold resumes after it. Elsewhere the
    block runs as it is."""
    if signal.getsignal(signal.SIGINT) is not _hold:
        yield
        return
    raise_if_interrupted()
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, _hold)


def raise_if_interrupted() -> None:
    """KeyboardInterrupt when a Ctrl-C came during the enclosing interrupts_deferred block and
    was not raised yet (a point where the caller can stop cleanly)."""
    if _held:
        _held.clear()
        raise KeyboardInterrupt
