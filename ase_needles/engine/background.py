"""Compiling the event loop in a second process while the first compiles the start.

A fresh install compiles the event loop for a scene's model, law and boundary on its first
run (``docs/performance.md``, "Cold start"): ``engine.loop.initialise`` when the engine is
built, then ``engine.loop.advance`` at the first call. Both link the same prediction, and
one process compiles them one after the other on one core. So when the engine is built
and ``advance`` is neither compiled nor in numba's cache for the scene's types, a child
process compiles it (``python -m ase_needles.engine.background``: the same types, the same
sources, the same cache) while this process compiles ``initialise``; the first call of
``advance`` waits for the child and loads its code from the cache. On two free cores
the start takes the longer of the two instead of their sum (the CPU time grows: both
compile the prediction), so a child is started only where a core is free (the load
average at most the cores less one), one at a time.

Nothing changes what is computed: the child's code is what this process would have
compiled (numba's cache, stamped by ``_cache``), and if the child fails or is not
started this process compiles as before. Two processes saving into one cache cannot
mix up their entries (``_cache`` locks numba's index while it saves; no child where it
cannot). ``ASE_NEEDLES_BACKGROUND_COMPILE=0`` turns it off, ``=1`` starts the child
whatever the load.
"""

import atexit
import os
import pickle
import subprocess
import sys

#: the running children, by the compiled function they compile
_CHILDREN = {}


def _wanted():
    """Whether to compile in a second process now: ``ASE_NEEDLES_BACKGROUND_COMPILE``
    ``0`` never, ``1`` always (where saves are locked), unset where a core is free."""
    from .._cache import locks_saves

    setting = os.environ.get("ASE_NEEDLES_BACKGROUND_COMPILE", "")
    if setting == "0" or not locks_saves():
        return False
    if any(child.poll() is None for child in _CHILDREN.values()):
        return False  # one at a time
    if setting == "1":
        return True
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    try:
        busy = os.getloadavg()[0]
    except (AttributeError, OSError):
        return False
    # a core free besides this process's: the child would otherwise take time from
    # other work (or from this process) and add its CPU time for nothing
    return cores >= 2 and busy <= cores - 1


def _cached(dispatcher, sig):
    """Whether numba's cache holds ``dispatcher``'s code for ``sig`` (stamped as now)."""
    cache = dispatcher._cache
    index = cache._cache_file._load_index()
    return cache._index_key(sig, dispatcher.targetctx.codegen()) in index


def start(dispatcher, args):
    """Compile ``dispatcher`` (a compiled function with ``cache=True``) for the types of
    ``args`` in a child process, unless it is compiled or cached already; return at once.
    Any failure here only means that this process compiles it itself, later."""
    if dispatcher in _CHILDREN and _CHILDREN[dispatcher].poll() is None:
        return
    if not _wanted():
        return
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        if sig in dispatcher.overloads or _cached(dispatcher, sig):
            return
        # the package's modules imported here: the child imports them, and so
        # registers the same models, laws and boundaries, before it reads the types
        modules = sorted(m for m in sys.modules if m.split(".")[0] == "ase_needles")
        payload = pickle.dumps(modules) + pickle.dumps(
            (dispatcher.py_func.__module__, dispatcher.py_func.__qualname__, sig))
        # the same sources as this process's, wherever the child's path would look
        here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        path = os.environ.get("PYTHONPATH")
        env = dict(os.environ, PYTHONPATH=here if not path else here + os.pathsep + path)
        child = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                 env=env)
        child.stdin.write(payload)
        child.stdin.close()
    except Exception:  # noqa: BLE001 - anything: compile here instead
        return
    _CHILDREN[dispatcher] = child


def wait(dispatcher):
    """Wait for the child compiling ``dispatcher``, if one was started (its code is then
    in the cache, where the next call finds it)."""
    child = _CHILDREN.pop(dispatcher, None)
    if child is not None:
        child.wait()


@atexit.register
def _stop_children():
    """At exit, stop the children still compiling (for an ``advance`` never called): a
    child stopped mid-save leaves at worst an index entry without its data file, which
    numba reads as not cached."""
    for child in _CHILDREN.values():
        if child.poll() is None:
            child.terminate()


def _child():
    import importlib

    stream = sys.stdin.buffer
    for name in pickle.load(stream):
        importlib.import_module(name)
    module, qualname, sig = pickle.load(stream)
    dispatcher = importlib.import_module(module)
    for part in qualname.split("."):
        dispatcher = getattr(dispatcher, part)
    dispatcher.compile(sig)


if __name__ == "__main__":
    _child()
