"""Helpers of the command-line tests: run the project's real commands and check how they fail."""

import hashlib
import os
import subprocess
import sys

BIN = os.path.dirname(sys.executable)


def run_cli(*argv, env=None, bound_by_permissions=False, timeout=300):
    """Run a console script of this project (`datagen`, `fpc-train`, `fpc-infer`, `fpc-metrics`)
    as a subprocess -> CompletedProcess (text). bound_by_permissions: as root, without the
    capabilities that let root ignore file modes, so a mode-0555 folder refuses it too."""
    cmd = [os.path.join(BIN, str(argv[0]))] + [str(a) for a in argv[1:]]
    if bound_by_permissions:
        cmd = without_permission_override() + cmd
    full_env = dict(os.environ, PYOPENGL_PLATFORM="egl", OMP_NUM_THREADS="1", **(env or {}))
    return subprocess.run(cmd, capture_output=True, text=True, env=full_env, timeout=timeout)


def rendered(out, scenes, seed, *overrides, views=1, size="320x240"):
    """`datagen render` of `scenes` scenes x `views` views (quiet, 1 worker, key=value overrides)
    into out; asserts it succeeded -> str(out)."""
    proc = run_cli("datagen", "render", "--scenes", scenes, "--views-per-scene", views, "--size", size,
                   "--seed", seed, "--workers", 1, "--quiet", "--out", out, *overrides)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return str(out)


def assert_one_line_error(proc, *needles, code=2):
    """The command failed with `code`, no traceback, and its last stderr line is one 'error: ...'
    line containing every needle."""
    assert proc.returncode == code, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    lines = [l for l in proc.stderr.replace("\r", "\n").splitlines() if l.strip()]
    errors = [l for l in lines if l.startswith("error:") or ": error:" in l]
    assert len(errors) == 1, lines[-5:]
    for needle in needles:
        assert str(needle) in errors[0], (needle, errors[0])
    return errors[0]


def snapshot(folder):
    """{relative path: bytes} of every file under `folder` (byte-identity checks)."""
    out = {}
    for root, _, files in os.walk(folder):
        for name in files:
            path = os.path.join(root, name)
            with open(path, "rb") as f:
                out[os.path.relpath(path, folder)] = f.read()
    return out


def tree_digest(folder):
    """{relative path: sha256 hex} of every file under `folder` (byte-identity of large trees)."""
    return {name: hashlib.sha256(data).hexdigest() for name, data in snapshot(folder).items()}


def without_permission_override():
    """argv prefix that runs a command bound by file modes: [] for a user other than root; for
    root, setpriv dropping CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH (root still owns the checkout,
    so it reads it wherever it lies, even under a mode-0700 folder)."""
    if os.geteuid() != 0:
        return []
    caps = "-dac_override,-dac_read_search"
    return ["setpriv", f"--inh-caps={caps}", f"--bounding-set={caps}", "--"]


def declared_entry_argv(name):
    """argv that runs console script `name` the way pyproject.toml declares it now (module:function),
    so a test does not depend on when the venv's scripts were generated."""
    import tomllib
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(root, "pyproject.toml"), "rb") as f:
        module, function = tomllib.load(f)["project"]["scripts"][name].split(":")
    code = f"import sys; sys.argv[0] = {name!r}; from {module} import {function}; sys.exit({function}())"
    return [sys.executable, "-c", code]


def signal_at(argv, seconds, signum=None, env=None, timeout=120):
    """Start argv (a list, e.g. declared_entry_argv(...) + args), send it `signum` (SIGINT) after
    `seconds` -> CompletedProcess (text) once it has ended."""
    import signal
    import time
    full_env = dict(os.environ, PYOPENGL_PLATFORM="egl", OMP_NUM_THREADS="1", **(env or {}))
    proc = subprocess.Popen([str(a) for a in argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=full_env)
    time.sleep(seconds)
    proc.send_signal(signal.SIGINT if signum is None else signum)
    out, err = proc.communicate(timeout=timeout)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def assert_interrupted(proc, line="interrupted", code=130):
    """The command ended on a signal as designed: `code`, no traceback, one `line` on stderr."""
    assert proc.returncode == code, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr[-3000:]
    lines = [l for l in proc.stderr.replace("\r", "\n").splitlines() if l.strip()]
    assert [l for l in lines if l.strip() == line] == [line], lines[-5:]
    assert not [l for l in lines if l.startswith("error:")], lines[-5:]


def make_fifo(path):
    """A named pipe at `path` (nobody writes to it: reading it would block forever)."""
    os.mkfifo(path)
    return path


def png_claiming(width, height):
    """The bytes of a valid PNG of a few dozen bytes (signature, IHDR and IEND with correct CRCs,
    a tiny zlib IDAT) whose header claims width x height RGB pixels: a decompression bomb's."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\x00" * 64)) + chunk(b"IEND", b""))


def run_cli_in(cwd, *argv, env=None, timeout=300):
    """run_cli with `cwd` as the current folder (relative paths such as '--out ..')."""
    cmd = [os.path.join(BIN, str(argv[0]))] + [str(a) for a in argv[1:]]
    full_env = dict(os.environ, PYOPENGL_PLATFORM="egl", OMP_NUM_THREADS="1", **(env or {}))
    return subprocess.run(cmd, capture_output=True, text=True, env=full_env, timeout=timeout, cwd=cwd)
