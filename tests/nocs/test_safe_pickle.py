"""The one pickle reader (nocs.safe_pickle): every form the NOCS / SPD / result files come in is
read (numpy arrays, dtypes and scalars at protocols 0-5, Python 2 pickles via latin-1), and a pickle
that names anything else is refused in one line without running it."""

import io
import os
import pickle
import struct

import numpy as np
import pytest

from clitools import assert_one_line_error, make_fifo, run_cli, snapshot
from nocs.errors import DataError
from nocs.label_io import encode_label, load_label
from nocs.results_io import load_result, no_gt_fields, result_record
from nocs.safe_pickle import (ALLOWED_GLOBALS, RefusedGlobal, _RestrictedUnpickler, loads,
                              read_pickle)


def _label():
    return {"class_ids": [1, 6], "instance_ids": [1, 2], "bboxes": np.array([[1, 2, 30, 40], [5, 6, 50, 60]]),
            "scales": np.array([0.2, 0.3], np.float32), "rotations": np.stack([np.eye(3)] * 2).astype(np.float32),
            "translations": np.array([[0.1, 0.0, 0.8], [0.0, 0.1, 1.0]], np.float32),
            "model_list": ["a", "b"], "sizes": np.full((2, 3), 0.5, np.float32),
            "handle_visibility": np.array([1, 0]), "note": {"set": {1, 2}, "scalar": np.float64(1.5),
                                                            "dtype": np.dtype("<f4"), "bytes": b"\xe9x"}}


@pytest.mark.parametrize("protocol", [0, 1, 2, 3, 4, 5])
def test_numpy_pickles_of_every_protocol_are_read_as_written(tmp_path, protocol):
    path = tmp_path / "0000_label.pkl"
    path.write_bytes(pickle.dumps(_label(), protocol=protocol))
    got = read_pickle(str(path))
    want = _label()
    assert got["note"] == want["note"] and got["model_list"] == ["a", "b"]
    for key in ("bboxes", "scales", "rotations", "translations", "sizes"):
        assert got[key].dtype == want[key].dtype
        np.testing.assert_array_equal(got[key], want[key])
    label = load_label(str(path))
    np.testing.assert_array_equal(label["translations"], want["translations"])


def _py2_array_float32(values):
    """A (rows, cols) float32 array as Python 2's cPickle wrote it (protocol 2, byte strings)."""
    arr = np.asarray(values, "<f4")
    data = arr.tobytes()
    short = lambda b: b"U" + bytes([len(b)]) + b
    return (b"cnumpy.core.multiarray\n_reconstruct\ncnumpy\nndarray\nK\x00\x85" + short(b"b") + b"\x87R"
            b"(K\x01K" + bytes([arr.shape[0]]) + b"K" + bytes([arr.shape[1]]) + b"\x86"
            b"cnumpy\ndtype\n" + short(b"f4") + b"K\x00K\x01\x87R"
            b"(K\x03" + short(b"<") + b"NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tb"
            b"\x89T" + struct.pack("<I", len(data)) + data + b"tb")


def test_a_python2_pickle_with_numpy_arrays_is_read_via_latin1(tmp_path):
    translations = [[1.5, -2.25, 0.75], [0.001, 3.0, -0.5]]      # bytes >= 0x80: not ASCII
    data = (b"\x80\x02}(U\x0ctranslationsq\x01" + _py2_array_float32(translations)
            + b"U\x04noteU\x02\xe9\xe9u.")
    path = tmp_path / "py2.pkl"
    path.write_bytes(data)
    got = read_pickle(str(path))
    assert got["note"] == "\xe9\xe9"
    assert got["translations"].dtype == np.float32
    np.testing.assert_array_equal(got["translations"], np.asarray(translations, np.float32))


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_payload_is_refused_naming_the_file_and_never_runs(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "0000_label.pkl"
    path.write_bytes(pickle.dumps({"class_ids": _Payload(marker)}, protocol=2))
    with pytest.raises(DataError, match="unsafe pickle.*system") as err:
        load_label(str(path))
    assert err.value.path == str(path)
    with pytest.raises(DataError, match="unsafe pickle"):
        load_result(str(path))
    for reducer in ((eval, ("1",)), (__import__, ("os",))):     # other builtins are not admitted either
        path.write_bytes(pickle.dumps(type("R", (), {"__reduce__": lambda self, r=reducer: r})(), protocol=4))
        with pytest.raises(DataError, match="unsafe pickle"):
            read_pickle(str(path))
    assert not marker.exists()


def test_fpc_metrics_eval_refuses_a_payload_result_in_one_line_and_runs_nothing(tmp_path):
    runs = tmp_path / "runs"
    runs.mkdir()
    good = result_record("a", "a.png", no_gt_fields(), {"class_ids": [], "bboxes": [], "RTs": [],
                                                       "scores": [], "extents": []})
    (runs / "results_a.pkl").write_bytes(pickle.dumps(good))
    marker = tmp_path / "ran"
    (runs / "results_b.pkl").write_bytes(pickle.dumps({"gt_class_ids": _Payload(marker)}))
    before = snapshot(tmp_path)
    proc = run_cli("fpc-metrics", "eval", runs, "--out", tmp_path / "eval")
    assert_one_line_error(proc, "results_b.pkl", "unsafe pickle", "posix.system")
    assert not marker.exists() and snapshot(tmp_path) == before


def test_a_fifo_in_place_of_a_pickle_is_refused_not_waited_on(tmp_path):
    fifo = make_fifo(str(tmp_path / "0000_label.pkl"))
    with pytest.raises(DataError, match="FIFO"):
        load_label(fifo)
    runs = tmp_path / "runs"
    runs.mkdir()
    make_fifo(str(runs / "results_x.pkl"))
    proc = run_cli("fpc-metrics", "eval", runs, "--out", tmp_path / "eval", timeout=120)
    assert_one_line_error(proc, "results_x.pkl", "FIFO", "not a regular file")


def test_labels_written_by_this_project_still_round_trip(tmp_path):
    path = tmp_path / "0000_label.pkl"
    label = {k: v for k, v in _label().items() if k != "note"}
    path.write_bytes(encode_label(label))
    np.testing.assert_array_equal(load_label(str(path))["bboxes"], label["bboxes"])


# The reviewed allow-list: each (module, name) a pickle may name, and what it resolves to. Widening
# nocs.safe_pickle.ALLOWED_GLOBALS must change this list too, by a reviewer who checked the callable
# cannot run code, open files or reach other objects (no exec, eval, getattr, __import__, ...).
_NUMPY_CORE = np._core if hasattr(np, "_core") else np.core
REVIEWED_SAFE = {
    **{(m, "set"): set for m in ("builtins", "__builtin__")},
    **{(m, "frozenset"): frozenset for m in ("builtins", "__builtin__")},
    **{(m, "complex"): complex for m in ("builtins", "__builtin__")},
    **{(m, "bytearray"): bytearray for m in ("builtins", "__builtin__")},
    ("_codecs", "encode"): __import__("_codecs").encode,
    ("collections", "OrderedDict"): __import__("collections").OrderedDict,
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    **{(f"numpy.{core}.multiarray", "_reconstruct"): _NUMPY_CORE.multiarray._reconstruct
       for core in ("core", "_core")},
    **{(f"numpy.{core}.multiarray", "scalar"): _NUMPY_CORE.multiarray.scalar for core in ("core", "_core")},
    **{(f"numpy.{core}.numeric", "_frombuffer"): _NUMPY_CORE.numeric._frombuffer
       for core in ("core", "_core")},
}


def test_the_allow_list_is_exactly_the_reviewed_safe_list():
    assert ALLOWED_GLOBALS == frozenset(REVIEWED_SAFE)


@pytest.mark.parametrize("module,name", sorted(REVIEWED_SAFE))
def test_each_allowed_global_resolves_to_its_reviewed_object(module, name):
    unpickler = _RestrictedUnpickler(io.BytesIO(b""))
    assert unpickler.find_class(module, name) is REVIEWED_SAFE[(module, name)]


_DANGEROUS = ["exec", "eval", "compile", "open", "getattr", "setattr", "delattr", "__import__",
              "globals", "locals", "vars", "breakpoint", "input", "type", "object", "memoryview",
              "__build_class__", "classmethod", "staticmethod", "super", "print", "exit", "help"]


def _global_call(module, name, arg, protocol):
    """Pickle bytes calling module.name(arg): GLOBAL opcode (protocol 0) or STACK_GLOBAL (4)."""
    if protocol == 0:
        return f"c{module}\n{name}\n(V{arg}\ntR.".encode()
    unicode = lambda s: b"\x8c" + bytes([len(s)]) + s.encode()
    return b"\x80\x04" + unicode(module) + unicode(name) + b"\x93" + unicode(arg) + b"\x85R."


@pytest.mark.parametrize("protocol", [0, 4])
@pytest.mark.parametrize("module", ["builtins", "__builtin__"])
@pytest.mark.parametrize("name", _DANGEROUS)
def test_a_pickle_calling_a_dangerous_builtin_is_refused_and_runs_nothing(tmp_path, name, module, protocol):
    marker = tmp_path / "ran"
    code = f"open({str(marker)!r}, 'w').close()"
    path = tmp_path / "0000_label.pkl"
    path.write_bytes(_global_call(module, name, code, protocol))
    with pytest.raises(DataError, match=f"unsafe pickle: it names {module}.{name},") as err:
        read_pickle(str(path))
    assert err.value.path == str(path)
    assert not marker.exists()


@pytest.mark.parametrize("module,name", [("numpy", "ndarray.tofile"), ("builtins", "set.__init__"),
                                         ("collections", "OrderedDict.fromkeys"), ("os", "system"),
                                         ("posix", "system"), ("subprocess", "Popen"), ("numpy", "load"),
                                         ("numpy.core.multiarray", "_reconstruct.__globals__"),
                                         ("builtins ", "set"), ("Builtins", "set")])
def test_dotted_attributes_of_allowed_globals_and_other_modules_are_refused(module, name):
    with pytest.raises(RefusedGlobal):
        loads(_global_call(module, name, "x", 4))


@pytest.mark.parametrize("data,error", [
    (b"", "EOFError"), (b"\xff", "UnpicklingError"), (b"I12x\n.", "ValueError"),
    (b"cbuiltins\nset\n(I1\ntR.", "TypeError"), (b"\x80\x02]I1\nI2\ns.", "IndexError"),
    (b"\x80\x04\x8e\xff\xff\xff\xff\xff\xff\xff\x7f", "OverflowError"),
    (b"cbuiltins\nbytearray\n(I99999999999999999\ntR.", "MemoryError"),
    (b"\x80\x02cbuiltins\nset\n)\x81}U\x01aK\x01sb.", "AttributeError"),
    (b"c_codecs\nencode\n(V\xe9\nVnope\ntR.", "LookupError"),
    (b"\x80\x02cnumpy\ndtype\nU\x02f4K\x00K\x01\x87R}U\x01xK\x01sb.", "SystemError"),
])
def test_a_corrupt_pickle_is_one_error_naming_the_file_whatever_breaks(tmp_path, data, error):
    path = tmp_path / "0000_label.pkl"
    path.write_bytes(data)
    with pytest.raises(DataError, match=rf"unreadable pickle \({error}: ") as err:
        read_pickle(str(path))
    assert err.value.path == str(path)

