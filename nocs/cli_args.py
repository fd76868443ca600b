"""The command lines' parser and argument types (datagen, fpc-train, fpc-infer, fpc-metrics).

ArgumentParser is argparse's whose error() raises nocs.errors.UsageError instead of printing the
usage and exiting: exit_on_data_error prints it, like every other error, as one 'error:' line
(exit 2). The types are argparse `type=` callables: a bad value raises ArgumentTypeError, which
argparse reports naming the option ('argument --scenes: 0 must be at least 1').
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from nocs.cameras import check_principal_point, intrinsics_size, parse_intrinsics, parse_size
from nocs.errors import DataError, UsageError


class ArgumentParser(argparse.ArgumentParser):
    """argparse.ArgumentParser whose errors are UsageError (one line, exit 2 in a command);
    its sub-command parsers are of this class too."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see {self.prog} --help)")


def checked(parse: Callable[[str], Any], check: Callable[[Any], Any]) -> Callable[[str], Any]:
    """A type that parses with `parse`, then calls check(value), whose ValueError or DataError
    becomes the ArgumentTypeError (its message, or the DataError's problem)."""
    def parse_and_check(text: str) -> Any:
        value = parse(text)
        try:
            check(value)
        except DataError as err:
            raise argparse.ArgumentTypeError(err.problem) from None
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
        return value

    return parse_and_check


def int_at_least(minimum: int) -> Callable[[str], int]:
    """Type: an integer >= minimum."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value} must be at least {minimum}")
        return value

    return parse


def finite_float(minimum: float | None = None, maximum: float | None = None) -> Callable[[str], float]:
    """Type: a finite number in [minimum, maximum] (either bound may be None)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        low_ok = minimum is None or value >= minimum
        high_ok = maximum is None or value <= maximum
        if not (math.isfinite(value) and low_ok and high_ok):
            bound = (f"in [{minimum:g}, {maximum:g}]" if minimum is not None and maximum is not None
                     else f">= {minimum:g}" if minimum is not None
                     else f"<= {maximum:g}" if maximum is not None else "")
            raise argparse.ArgumentTypeError(f"{text} must be a finite number {bound}".rstrip())
        return value

    return parse


def image_size(minimum: int = 1, words: Sequence[str] = ()) -> Callable[[str], Any]:
    """Type: 'WxH' -> (width, height) with sides >= minimum px (nocs.cameras.parse_size), or
    one of `words` as given (e.g. 'checkpoint')."""
    def parse(text: str) -> Any:
        if text in words:
            return text
        try:
            return parse_size(text, minimum=minimum)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None

    return parse


def intrinsics_text(text: str) -> str:
    """Type: 'camera' | 'real' | 'fx,fy,cx,cy' | 'fx,fy,cx,cy@WxH' (nocs.cameras.parse_intrinsics),
    as given; numbers that state their size have their principal point checked too (bare ones
    are checked against each image they are used for)."""
    try:
        stated = intrinsics_size(text)
        intrinsics = parse_intrinsics(text, *(stated or (640, 480)))
        if stated is not None:
            check_principal_point(intrinsics, "intrinsics")
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return text
