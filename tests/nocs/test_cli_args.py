import pytest

from nocs.cli_args import ArgumentParser, checked, finite_float, image_size, int_at_least
from nocs.errors import CommandFailed, DataError, UsageError, exit_on_data_error


def _parser():
    p = ArgumentParser(prog="tool")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run")
    r.add_argument("--n", type=int_at_least(1), default=1)
    r.add_argument("--x", type=finite_float(0, 1))
    r.add_argument("--size", type=checked(image_size(words=("auto",)), _at_most_9000_px))
    return p


def _at_most_9000_px(size):
    if size != "auto" and size[0] > 9000:
        raise DataError("--size", f"image size {size[0]}x{size[1]}: too large")


@pytest.mark.parametrize("argv,message", [
    (["run", "--n", "0"], "argument --n: 0 must be at least 1"),
    (["run", "--n", "two"], "argument --n: 'two' is not an integer"),
    (["run", "--x", "nan"], "argument --x: nan must be a finite number in [0, 1]"),
    (["run", "--x", "2"], "argument --x: 2 must be a finite number in [0, 1]"),
    (["run", "--size", "64"], "argument --size: size '64': expected WxH"),
    (["run", "--size", "9999x10"], "argument --size: image size 9999x10: too large"),
    (["run", "--bogus"], "unrecognized arguments: --bogus"),
    ([], "the following arguments are required: command"),
])
def test_every_bad_command_line_is_one_usage_error_naming_the_option(argv, message):
    with pytest.raises(UsageError) as err:
        _parser().parse_args(argv)
    assert str(err.value).startswith(message) and str(err.value).endswith("--help)")


def test_good_values_and_words_parse():
    args = _parser().parse_args(["run", "--n", "3", "--x", "0.5", "--size", "64x48"])
    assert (args.n, args.x, args.size) == (3, 0.5, (64, 48))
    assert _parser().parse_args(["run", "--size", "auto"]).size == "auto"


def test_a_command_prints_usage_errors_and_failures_in_one_line_with_their_codes(capsys):
    @exit_on_data_error
    def main(argv):
        _parser().parse_args(argv)
        raise CommandFailed("training diverged at step 2", code=3)

    with pytest.raises(SystemExit) as exit_:
        main(["run", "--n", "0"])
    assert exit_.value.code == 2
    assert capsys.readouterr().err == "error: argument --n: 0 must be at least 1 (see tool run --help)\n"
    with pytest.raises(SystemExit) as exit_:
        main(["run"])
    assert exit_.value.code == 3 and capsys.readouterr().err == "error: training diverged at step 2\n"
