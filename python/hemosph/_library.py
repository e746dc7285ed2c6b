"""Finding and loading libhemosph, the version check, and the package's exception."""

import ctypes
import ctypes.util
import os

from . import _abi


class HemosphError(Exception):
    """An error of the library, or of this package around it.

    `result` is the library's hsph_result code (an int; None for errors of this package's own, such as
    a library that cannot be found), `result_name` its C name ("HSPH_ERROR_PARSE"), and `message` the
    library's detail: the world's hsph_world_last_error(), or the error text a scene call filled in,
    which names the file, the line and the key of a bad scene.
    """

    def __init__(self, result, message, function=None):
        self.result = result
        self.result_name = _abi.RESULT_NAMES.get(result, "unknown result code") if result is not None else None
        self.message = message
        self.function = function
        where = f"{function}: " if function else ""
        code = f" [{self.result_name}]" if self.result_name else ""
        super().__init__(f"{where}{message}{code}")


class LibraryError(HemosphError):
    """libhemosph cannot be found or loaded, or is of a version this package does not mirror."""

    def __init__(self, message):
        super().__init__(None, message)


# The file name of the ABI this package mirrors: the SONAME (Makefile: SONAME_MAJOR), so that a source
# tree with a newer, incompatible build is not picked up by its unversioned link.
_SONAME = f"libhemosph.so.{_abi.VERSION_MAJOR}"
_loaded = None


def _candidates(path):
    """Where to look, in order, as (how it was found, path or name)."""
    if path is not None:
        yield "the path given", os.fspath(path)
        return
    env = os.environ.get("HEMOSPH_LIBRARY")
    if env:
        yield "HEMOSPH_LIBRARY", env
        return
    # python/hemosph/ in a source tree: the library of `make` is in build/lib/ beside python/.
    tree = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, os.pardir, "build", "lib", _SONAME)
    if os.path.exists(tree):
        yield "the source tree's build", os.path.normpath(tree)
    found = ctypes.util.find_library("hemosph")
    if found:
        yield "the system (ctypes.util.find_library)", found
    # find_library does not search LD_LIBRARY_PATH on every system; the loader itself does.
    yield "the dynamic loader", _SONAME


def load_library(path=None):
    """Load libhemosph and check its version; returns the ctypes.CDLL. Later calls return the library
    already loaded (one per process: its process-wide hooks are shared by every world).

    Search order: `path`; else $HEMOSPH_LIBRARY; else build/lib/ of the source tree this package sits
    in; else ctypes.util.find_library("hemosph"); else the dynamic loader's own search for the SONAME.
    Raises LibraryError when none loads, when the library's major version is not the one mirrored here
    (the structs would not match), or when it is older than the mirrored header.
    """
    global _loaded
    if _loaded is not None:
        if path is not None and os.path.realpath(os.fspath(path)) != os.path.realpath(_loaded._name):
            raise LibraryError(f"libhemosph is already loaded from {_loaded._name}; cannot load {path} too")
        return _loaded
    tried = []
    for how, where in _candidates(path):
        try:
            lib = ctypes.CDLL(where)
        except OSError as e:
            tried.append(f"{where} ({how}): {e}")
            continue
        _check_version(lib, where)
        try:
            _abi.declare(lib)
        except AttributeError as e:
            raise LibraryError(f"{where}: lacks a function of the hemosph {_abi.VERSION_MAJOR}.x API: {e}")
        _loaded = lib
        return lib
    raise LibraryError("cannot load libhemosph; tried " + "; ".join(tried) +
                       ". Build it with `make`, or set HEMOSPH_LIBRARY to the library's path")


def _check_version(lib, where):
    try:
        number = lib.hsph_version_number
        number.restype, number.argtypes = ctypes.c_int, []
        string = lib.hsph_version_string
        string.restype, string.argtypes = ctypes.c_char_p, []
    except AttributeError:
        raise LibraryError(f"{where} is not libhemosph (no hsph_version_number)")
    have, text = number(), string().decode()
    if have // 10000 != _abi.VERSION_MAJOR or have < _abi.VERSION_NUMBER:
        raise LibraryError(f"{where} is hemosph {text} ({have}); this package mirrors the ABI of "
                           f"{_abi.VERSION_MAJOR}.x from {_abi.VERSION_NUMBER // 10000}."
                           f"{_abi.VERSION_NUMBER // 100 % 100}.{_abi.VERSION_NUMBER % 100} on: use a "
                           f"libhemosph.so.{_abi.VERSION_MAJOR} of at least that version")


def library():
    """The loaded library, loading it (load_library()) on first use."""
    return _loaded if _loaded is not None else load_library()


def version():
    """The loaded library's version string, e.g. "1.0.0"."""
    return library().hsph_version_string().decode()


def check(result, function, message):
    """Raise HemosphError unless `result` is HSPH_OK."""
    if result != _abi.OK:
        raise HemosphError(result, message() if callable(message) else message, function)
