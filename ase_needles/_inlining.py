"""numba's IR inlining (``inline="always"``): the callee's untyped IR made once.

At every call site of a function compiled with ``inline="always"`` numba runs the whole
untyped pipeline of the callee again (bytecode, IR, its rewrites and its own inlining:
``InlineWorker.run_untyped_passes``), then copies the result twice, once to splice in
and once to return. In the main job there are about 80 such call sites of some 25
small engine helpers (cell indices, tree updates, event bookkeeping), and their
untyped pipelines were about a third of the inlining's 1.9 s (``docs/performance.md``,
"Cold start").

The untyped IR of a function depends on its bytecode, on the values of the globals
and closure variables it reads (frozen into the IR as constants) and on the compiler's
flags. So it is kept per function and flags, with the objects it read, and made again
where any of those is not the same object as when it was made. numba copies the IR
before changing any of it (``inline_ir`` deep-copies the callee's blocks first), so the
kept IR is never changed, and every call site gets the IR a fresh pipeline would have
made.

Only this package's functions are kept, and only for the untyped inlining (numba's
typed inlining of overloads asks for the IR in SSA form and changes it).

The copies (``InlineWorker.inline_ir``) were the other half of the inlining's time: 1.9 s
of a cold main job's CPU (``docs/performance.md``, "Cold start"). numba deep-copies the
callee's blocks one at a time, and every copy of a block copies the callee's whole scope
again (each variable refers to it), so a copy costs the callee's blocks times its
variables; then it copies that copy once more, to return an unchanged callee IR that
the untyped inlining (``InlineInlinables``, through ``inline_function``) throws away.
For this package's functions the blocks are copied here in one ``deepcopy``, the scope
once for all of them, as numba's copy would have it had its blocks been copied together,
and ``inline_ir`` is handed those copies; its second copy is the first one itself
(``_Copies``). The IR spliced into the caller is the same. ``inline_function`` then
returns as the callee's IR the one spliced in, not a copy of it.

Installed with the cache locator when numba is imported (``_cache._install_locator``).
"""

import builtins
import copy as _copy
import types as _pytypes

_PACKAGE = "ase_needles"
#: per (function, flags): (what it read, its untyped IR without SSA)
_KEPT = {}
_MISSING = object()


def _names(code):
    """The global names ``code`` and the code nested in it may read."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, _pytypes.CodeType):
            names |= _names(const)
    return names


def _read(func):
    """What the IR of ``func`` may have frozen: its globals (or builtins) by name and its
    closure's contents."""
    g = func.__globals__
    read = [(name, g.get(name, getattr(builtins, name, _MISSING)))
            for name in sorted(_names(func.__code__))]
    for cell in func.__closure__ or ():
        try:
            read.append(("", cell.cell_contents))
        except ValueError:  # an empty cell
            read.append(("", _MISSING))
    return read


def _same(a, b):
    return len(a) == len(b) and all(x[0] == y[0] and x[1] is y[1]
                                    for x, y in zip(a, b, strict=True))


def _ours(func):
    module = getattr(func, "__module__", None) or ""
    return module == _PACKAGE or module.startswith(_PACKAGE + ".")


class _Copies:
    """What ``inline_ir`` finds as its module's ``copy``: ``copy`` itself, except that
    while one of this package's functions is inlined (``active``, set by
    ``inline_function``), a deep copy of one of the callee's blocks is the copy made
    beforehand, and a deep copy of that copy is itself (numba copies it again only to
    return it)."""

    def __init__(self):
        #: ``id`` of a callee's block, or of its copy -> the copy, during an inlining
        self.active = None

    def deepcopy(self, x, memo=None):
        if self.active is not None and memo is None:
            made = self.active.get(id(x))
            if made is not None:
                return made
        return _copy.deepcopy(x, memo)

    def __getattr__(self, name):
        return getattr(_copy, name)


_COPIES = _Copies()


def _install_copies(icc, InlineWorker):
    """Have ``inline_function`` copy this package's callees once (``_Copies``), where
    this numba's ``inline_closurecall`` copies with its module's ``copy.deepcopy``."""
    inline_function = getattr(InlineWorker, "inline_function", None)
    if (inline_function is None or getattr(icc, "copy", None) is not _copy
            or not hasattr(InlineWorker, "inline_ir")):
        return

    def inline_function_copied_once(self, caller_ir, block, i, function, arg_typs=None):
        if not _ours(function) or _COPIES.active is not None:
            return inline_function(self, caller_ir, block, i, function, arg_typs=arg_typs)
        callee_ir = self.run_untyped_passes(function)
        # one memo for all the blocks: the scope they share copied once
        copies = _copy.deepcopy(callee_ir.blocks)
        active = {}
        for label, original in callee_ir.blocks.items():
            active[id(original)] = active[id(copies[label])] = copies[label]
        _COPIES.active = active
        try:
            return self.inline_ir(caller_ir, block, i, callee_ir,
                                  function.__code__.co_freevars, arg_typs=arg_typs)
        finally:
            _COPIES.active = None

    icc.copy = _COPIES
    InlineWorker.inline_function = inline_function_copied_once


def install():
    """Install the kept IR on numba's ``InlineWorker`` (once; nothing where this numba
    has no ``InlineWorker.run_untyped_passes``)."""
    try:
        from numba.core import inline_closurecall as icc
        from numba.core.inline_closurecall import InlineWorker
    except ImportError:
        return
    run = getattr(InlineWorker, "run_untyped_passes", None)
    if run is None or getattr(run, "_ase_needles", False):
        return

    def run_untyped_passes_once(self, func, enable_ssa=False):
        # with SSA: the typed inlining of overloads, which changes the IR it gets
        if enable_ssa or self.flags is None or not _ours(func):
            return run(self, func, enable_ssa)
        # the flags as the run sets them
        flags = sorted((k, v) for k, v in self.flags.values().items() if k != "enable_ssa")
        key = (func, repr(flags))
        read = _read(func)
        kept = _KEPT.get(key)
        if kept is not None and _same(kept[0], read):
            # as numba's own run leaves them
            self.flags.enable_ssa = False
            return kept[1]
        ir = run(self, func, enable_ssa)
        _KEPT[key] = (read, ir)
        return ir

    run_untyped_passes_once._ase_needles = True
    InlineWorker.run_untyped_passes = run_untyped_passes_once
    _install_copies(icc, InlineWorker)
