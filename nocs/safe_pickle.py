"""The one pickle reader of the project: a restricted unpickler for the field's pickle formats.

NOCS / SPD labels and NOCS result pickles hold dicts, lists, tuples, sets, str, bytes, numbers,
bool, None and numpy arrays, dtypes and scalars (protocols 0-5, and Python 2 pickles, whose byte
strings are read as latin-1). Only the globals those need are admitted; anything else a pickle
names (os.system, builtins.eval, a class with a __reduce__ payload, ...) is refused before it is
built, so a file from elsewhere cannot run code when it is loaded.
"""

from __future__ import annotations

import io
import pickle
from typing import Any

import numpy as np

from nocs.errors import DataError
from nocs.input_files import read_bytes
from nocs.type_aliases import StrPath

_BUILTINS = {"set", "frozenset", "complex", "bytearray"}
_NUMPY_CORE = {"multiarray": {"_reconstruct", "scalar"}, "numeric": {"_frombuffer"}}
ALLOWED_GLOBALS = frozenset(
    {(module, name) for module in ("builtins", "__builtin__") for name in _BUILTINS}
    | {("_codecs", "encode"), ("collections", "OrderedDict"), ("numpy", "ndarray"), ("numpy", "dtype")}
    | {(f"numpy.{core}.{sub}", name) for core in ("core", "_core")
       for sub, names in _NUMPY_CORE.items() for name in names})
"""(module, name) pairs a pickle may name: Python 2 and 3 spellings, numpy 1 and 2 module paths."""

_NUMPY_CORE_MODULE = "numpy._core" if hasattr(np, "_core") else "numpy.core"


class RefusedGlobal(pickle.UnpicklingError):
    """The pickle names a global outside ALLOWED_GLOBALS."""


class _RestrictedUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in ALLOWED_GLOBALS:
            raise RefusedGlobal(f"it names {module}.{name}, which the NOCS formats never hold "
                                "(refused, not run)")
        if module.startswith(("numpy.core.", "numpy._core.")):   # numpy 1 and 2 spell it differently
            module = _NUMPY_CORE_MODULE + module[module.index(".", 6):]
        return super().find_class(module, name)


def loads(data: bytes, encoding: str = "ASCII") -> Any:
    """Unpickle bytes with the restricted unpickler (pickle.UnpicklingError for a refused global)."""
    return _RestrictedUnpickler(io.BytesIO(data), encoding=encoding).load()


def read_pickle(path: StrPath) -> Any:
    """Read a pickle file of the NOCS formats -> the object; Python 2 pickles of numpy arrays (as
    NOCS-era tools wrote them) are read again with latin-1. DataError naming the file when it is
    missing, not a regular file, unreadable, corrupt or names a global that is not admitted."""
    data = read_bytes(path)
    try:
        try:
            return loads(data)
        except UnicodeDecodeError:
            return loads(data, encoding="latin1")
    except RefusedGlobal as err:
        raise DataError(path, f"unsafe pickle: {err}") from None
    except (pickle.UnpicklingError, EOFError, AttributeError, ValueError, TypeError, ImportError,
            IndexError, KeyError, OverflowError, MemoryError, LookupError, SystemError) as err:
        # LookupError: _codecs.encode with an unknown codec; SystemError: numpy's dtype state check
        raise DataError(path, f"unreadable pickle ({type(err).__name__}: {err})") from None
