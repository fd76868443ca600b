"""One error type for bad input files, and the CLI wrapper that turns it into a one-line message."""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import sys
import threading
import warnings

TYPE_CHECKING = False   # typing's flag (pyproject: mypy's always_true), without importing typing:
if TYPE_CHECKING:       # a console script loads this module before its Ctrl-C handling, so it
    from collections.abc import Callable, Iterator    # imports nothing but what it runs on
    from typing import Any, NoReturn

    from nocs.type_aliases import StrPath


class DataError(Exception):
    """A file that cannot be used: `str(err)` is '<path>: <problem>' on one line."""

    def __init__(self, path: StrPath, problem: str) -> None:
        self.path = str(path)
        self.problem = " ".join(str(problem).split())
        super().__init__(f"{self.path}: {self.problem}")

    def __reduce__(self) -> tuple[Any, tuple[str, str]]:  # keeps the error intact across worker processes
        return DataError, (self.path, self.problem)


class ConfigError(ValueError):
    """A config that cannot be used: one line naming the key (and its source), value, expectation."""


class SkippedInput(UserWarning):
    """An input (a mesh, a background frame) left out because it cannot be used; the message
    names it and the problem. Inside a command (exit_on_data_error) it prints as one line."""


def _show_skipped_in_one_line(previous: Callable[..., Any]) -> Callable[..., None]:
    def show(message: str, category: type[Warning], filename: str, lineno: int, file: Any | None = None,
             line: str | None = None) -> None:
        if issubclass(category, SkippedInput):
            print(f"warning: {message}", file=file or sys.stderr)
        else:
            previous(message, category, filename, lineno, file, line)
    return show


class UsageError(ValueError):
    """A command line that cannot be used (a bad or missing option, options that conflict): one
    line naming the option and the problem (nocs.cli_args.ArgumentParser raises it)."""


class CommandFailed(Exception):
    """A command that ran but failed (e.g. training diverged): one line, exit `code`."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = int(code)


class Terminated(KeyboardInterrupt):
    """SIGTERM in a command's main process (handled like Ctrl-C: clean-up runs, one line)."""


INTERRUPTED = {signal.SIGINT: ("interrupted", 130), signal.SIGTERM: ("terminated", 143)}
"""Signal -> (the line printed, the exit status)."""


def _interrupt_line(err: BaseException) -> tuple[str, int]:
    return INTERRUPTED[signal.SIGTERM if isinstance(err, Terminated) else signal.SIGINT]


def _exit_at_once(signum: int, frame: Any) -> NoReturn:
    """While a command's modules load, nothing is written yet: say so in one line and exit."""
    line, code = INTERRUPTED[signal.Signals(signum)]
    os.write(2, line.encode() + b"\n")
    os._exit(code)


def _terminated_handler(main_pid: int) -> Callable[[int, Any], None]:
    """SIGTERM handler: Terminated in the process `main_pid`, so the running step's clean-up
    (temporary files) runs; a forked worker (a data loader's) gets SIGTERM's default action."""
    def terminated(signum: int, frame: Any) -> None:
        if os.getpid() != main_pid:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            os.kill(os.getpid(), signal.SIGTERM)
            return
        raise Terminated()

    return terminated


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While a command's main runs in the main thread with SIGTERM's default action, SIGTERM
    raises Terminated (the previous handling comes back afterwards)."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return
    previous = signal.signal(signal.SIGTERM, _terminated_handler(os.getpid()))
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _handle_signals_after_loading(main_pid: int) -> None:
    """SIGINT raises KeyboardInterrupt, SIGTERM Terminated (_terminated_handler)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _terminated_handler(main_pid))


def run_console(load_main: Callable[[], Callable[[], Any]]) -> Any:
    """A console script's body: load_main() imports the command's heavy modules and returns its
    `main` (decorated with exit_on_data_error); Ctrl-C or SIGTERM at any moment ends in one line
    ('interrupted' exit 130, 'terminated' exit 143), during the 1-1.5 s of imports too."""
    for signum in INTERRUPTED:
        signal.signal(signum, _exit_at_once)
    main = load_main()
    _handle_signals_after_loading(os.getpid())
    try:
        return main()
    except KeyboardInterrupt as err:          # outside main's own handler
        line, code = _interrupt_line(err)
        print(line, file=sys.stderr)
        raise SystemExit(code) from None


def exit_on_data_error(main: Callable[..., Any]) -> Callable[..., Any]:
    """Decorate a CLI `main(argv)`: bad input and file-system faults end in one line and exit 2.

    DataError -> 'error: <path>: <problem>'; ConfigError, UsageError (a bad command line) ->
    'error: <message>'; CommandFailed -> 'error: <message>' and its exit code; OSError (a full
    disk, a read-only folder, permission denied) -> 'error: <path>: <OS reason>'; Ctrl-C ->
    'interrupted' and exit 130, SIGTERM (run_console) -> 'terminated' and exit 143 (work already
    written stays; rerun to resume where supported). A SkippedInput warning prints as
    'warning: <message>'.
    """

    @functools.wraps(main)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            with _sigterm_raises(), warnings.catch_warnings():
                warnings.showwarning = _show_skipped_in_one_line(warnings.showwarning)
                return main(*args, **kwargs)
        except (DataError, ConfigError, UsageError) as err:
            print(f"error: {err}", file=sys.stderr)
            raise SystemExit(2) from None
        except CommandFailed as err:
            print(f"error: {err}", file=sys.stderr)
            raise SystemExit(err.code) from None
        except OSError as err:
            where = err.filename if err.filename is not None else "output"
            print(f"error: {where}: {err.strerror or err}", file=sys.stderr)
            raise SystemExit(2) from None
        except KeyboardInterrupt as err:
            line, code = _interrupt_line(err)
            print(line, file=sys.stderr)
            raise SystemExit(code) from None

    return wrapper
