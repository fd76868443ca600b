"""Ctrl-C that no library swallows: trimesh's optional imports catch BaseException (so a
KeyboardInterrupt while they load is lost and the run goes on), hence datagen loads them, and
opens its GL context, with SIGINT held and raised afterwards (`interrupts_deferred`)."""

import contextlib
import signal
import threading


@contextlib.contextmanager
def interrupts_deferred():
    """Run the block with SIGINT recorded instead of raised; raise KeyboardInterrupt after it when
    one came. Outside the main thread, or where SIGINT is not Python's default handler (ignored,
    or the caller's own), the block runs as it is."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield
        return
    caught = []
    signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if caught:
        raise KeyboardInterrupt
