"""numba's on-disk cache, keyed on every source file compiled code can depend on.

numba (``cache=True``) stamps each cached function with its own source file only. The
event loop is compiled from kernels spread over ``engine/``, ``models/``, ``laws.py``,
``vec.py`` and ``trig.py``, and inlined into ``engine/loop.py``'s functions: after an
edit of, say, ``vec.dot`` in an editable install, numba would load the old loop from
``engine/__pycache__`` and run the old ``dot`` without a word.

So the package installs its own cache locator, asked before numba's: for a function
defined in this package it keeps numba's usual place (the source's ``__pycache__``) but
stamps the cache with the paths, sizes and checksums of all the ``COMPILED`` sources.
Editing any of them makes every cached function of the package stale, and numba
recompiles it on first use (about half a minute for the event loop; a process started before
the edit keeps its own stamp, so a subprocess started after it compiles afresh). Functions
outside the
package are left to numba's own locators. Where ``__pycache__`` is not writable (an
installation in a read-only ``site-packages``, whose sources do not change) the
locator steps aside and numba's user-wide cache is used as before. With
``NUMBA_CACHE_DIR`` set, the package's cache goes there (numba's layout), stamped the
same way: ``benchmarks/bench_compile.py`` points it at an empty folder for a cold start.

The locator is installed when numba is imported (``_hooks.after_import``), so
``import ase_needles`` does not import numba itself; with it ``_codegen``, which makes a
large callee's machine code once and has its callers' cache entries carry it, and
``_wrappers``, which leaves out the Python wrapper of a function only compiled code calls:
they change how a library is put together and cached, not what it computes.
"""

import functools
import os
import zlib

from ._hooks import after_import

PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))
#: the sources compiled code is built from: folders and files of the package. Nothing
#: under them imports the package's other modules (``tests/test_packaging.py`` checks),
#: so compiled code cannot depend on those. ``errors.py`` holds no compiled code, but the
#: models import it. Nor do ``_codegen.py`` and ``_wrappers.py``, but they decide what a
#: cache entry holds (a caller's entry carries its large callees' object code; a
#: function's entry has no Python wrapper where only compiled code called it): after an
#: edit of either no entry of the old form is loaded.
COMPILED = ("engine", "models", "_codegen.py", "_wrappers.py", "driving.py", "errors.py",
            "laws.py", "rng.py", "trig.py", "vec.py")


def compiled_sources():
    """Paths of the ``COMPILED`` sources, sorted."""
    paths = []
    for entry in COMPILED:
        path = os.path.join(PACKAGE_DIR, entry)
        if os.path.isdir(path):
            paths += [os.path.join(path, f) for f in os.listdir(path) if f.endswith(".py")]
        else:
            paths.append(path)
    return sorted(paths)


@functools.lru_cache(maxsize=1)
def source_stamp():
    """``(relative path, size, CRC-32)`` of every ``COMPILED`` source, as a tuple.

    A checksum, not a cryptographic hash: it guards against edits, not against
    tampering, and ``hashlib`` would cost ``import ase_needles`` more than everything
    else (it loads OpenSSL). Computed once per process, at ``import ase_needles``
    (``configure``): before Python reads any of those sources. A file edited after that
    can only make the process store code newer than its stamp, which the next process
    (stamped with the edit) does not load; the reverse, old code under a new stamp,
    would be loaded as current.
    """
    stamp = []
    for path in compiled_sources():
        with open(path, "rb") as f:
            data = f.read()
        stamp.append((os.path.relpath(path, PACKAGE_DIR), len(data), zlib.crc32(data)))
    return tuple(stamp)


def _own_stamp(py_file):
    """The stamp of a compiled function's own file when it is not one of the ``COMPILED``
    sources (e.g. ``boltzmann.py``, whose loops import the kernels): without it an edit of
    that file alone would load its old compiled code. Empty for the ``COMPILED`` sources,
    whose stamps are unchanged by this."""
    path = os.path.abspath(py_file)
    if path in compiled_sources():
        return ()
    with open(path, "rb") as f:
        data = f.read()
    return ((os.path.relpath(path, PACKAGE_DIR), len(data), zlib.crc32(data)),)


def _in_package(py_file):
    try:
        return os.path.commonpath([os.path.abspath(py_file), PACKAGE_DIR]) == PACKAGE_DIR
    except ValueError:  # another drive
        return False


def _install_locator():
    from numba.core import caching

    # numba 0.68 made the class public; older versions (down to our 0.59) call it
    # _CacheImpl. Its list of locators is asked in order, the first taker wins.
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    if any(getattr(c, "_ase_needles", False) for c in impl._locator_classes):
        return

    class PackageSourcesLocator(caching._CacheLocator):
        """numba's in-tree cache place, stamped with ``source_stamp()``."""

        _ase_needles = True

        def __init__(self, py_func, py_file):
            from numba.core import config

            self._lineno = py_func.__code__.co_firstlineno
            if config.CACHE_DIR:
                # a cache folder the user asked for (``NUMBA_CACHE_DIR``), as numba's own
                # locator places it, still stamped with all the sources
                self._cache_path = os.path.join(config.CACHE_DIR,
                                                self.get_suitable_cache_subpath(py_file))
            else:
                self._cache_path = os.path.join(os.path.dirname(py_file), "__pycache__")
            self._own = _own_stamp(py_file)

        def get_cache_path(self):
            return self._cache_path

        def ensure_cache_path(self):
            super().ensure_cache_path()
            _LOCKED.add(self._cache_path)

        def get_source_stamp(self):
            return source_stamp() + self._own

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            if not _in_package(py_file):
                return None
            self = cls(py_func, py_file)
            try:
                self.ensure_cache_path()
            except OSError:
                return None
            return self

    impl._locator_classes.insert(0, PackageSourcesLocator)
    _lock_saves(caching.IndexDataCacheFile)
    # and the large compiled callees' machine code made once (``_codegen``)
    from . import _codegen, _flags, _inlining, _wrappers

    _codegen.install()
    # and no Python wrappers for what only compiled code calls (``_wrappers``)
    _wrappers.install()
    # and the untyped IR of an inlined helper made once, not at every call site
    _inlining.install()
    # and numba's compiler flags hashed and compared cheaply (``_flags``)
    _flags.install()


#: the cache folders of the package's functions, whose saves are locked
_LOCKED = set()
#: the lock file in each, next to numba's index and data files
LOCK_NAME = "ase_needles.lock"


def _lock_saves(cache_file):
    """Make numba's save of a cache entry (``IndexDataCacheFile.save``: read the index,
    add the entry and its data file's number, write both) exclusive between processes
    for the package's cache folders, with a POSIX file lock.

    numba writes each file atomically but does not lock the read-modify-write of the
    index: two processes saving two types of one function at once (two test workers,
    two Dask workers, two runs started together on a fresh install) could both number
    their data file 1, and the index would then name one type's code for the other.
    Where ``fcntl`` is missing saves stay as numba has them."""
    try:
        import fcntl
    except ImportError:
        return
    if getattr(cache_file.save, "_ase_needles", False):
        return
    save = cache_file.save

    def locked_save(self, key, data):
        if self._cache_path not in _LOCKED:
            return save(self, key, data)
        with open(os.path.join(self._cache_path, LOCK_NAME), "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file is closed
            return save(self, key, data)

    locked_save._ase_needles = True
    cache_file.save = locked_save


def configure():
    """Stamp the sources, and install the locator now if numba is imported, else as soon
    as it is."""
    source_stamp()
    after_import("numba", _install_locator)
