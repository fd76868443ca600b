"""One error type for bad input files, and the CLI wrapper that turns it into a one-line message."""

import functools
import sys


class DataError(Exception):
    """A file that cannot be used: `str(err)` is '<path>: <problem>' on one line."""

    def __init__(self, path, problem):
        self.path = str(path)
        self.problem = " ".join(str(problem).split())
        super().__init__(f"{self.path}: {self.problem}")

    def __reduce__(self):  # keeps the error intact across worker processes
        return DataError, (self.path, self.problem)


def exit_on_data_error(main):
    """Decorate a CLI `main(argv)`: a DataError prints 'error: <path>: <problem>' and exits 2."""

    @functools.wraps(main)
    def wrapper(*args, **kwargs):
        try:
            return main(*args, **kwargs)
        except DataError as err:
            print(f"error: {err}", file=sys.stderr)
            raise SystemExit(2) from None

    return wrapper
