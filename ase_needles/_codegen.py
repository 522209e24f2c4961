"""Linking a large compiled callee after, not before, its caller's optimisation.

numba (``CPUCodeLibrary.finalize``) links the optimised module of every compiled function
a function calls into that function's module and runs LLVM's module pipeline over the
whole, so that LLVM can inline small callees. A callee far beyond LLVM's inlining
threshold, such as the event loop's prediction (``engine.loop._predict``, about 15,000
instructions), is not inlined anywhere: its already optimised code is only optimised
again in every caller's library (``advance``, ``initialise``), half of each one's LLVM
time, for the same code (``docs/performance.md``, "Cold start").

So the package's libraries link such a callee after their own pipeline: their code is
optimised with the small callees visible as before, then the large callee's optimised
module is linked in as it is and what nothing calls is dropped (LLVM's global dead code
elimination). Each library still holds all the code it runs (numba's cache keeps one
self-contained object per function). A callee is linked late if its own function is one
of this package's (its mangled name), is not ``alwaysinline`` and has at least
``LATE_MIN_INSTRUCTIONS``; every other library is finalised by numba as before.

Installed with the cache locator when numba is imported (``_cache._install_locator``).
"""

#: own functions of at least this many LLVM instructions are linked after the caller's
#: pipeline: far above what LLVM's inliner takes (a cost threshold of 250 at O3, about
#: 50 instructions), so LLVM inlined none of them before either
LATE_MIN_INSTRUCTIONS = 2000
#: the mangled prefix of this package's functions (``_ZN`` and the length of the name)
_PREFIX = "_ZN11ase_needles"


def _late(library):
    """Whether ``library`` (finalised) is linked after its callers' pipelines."""
    late = getattr(library, "_ase_needles_late", None)
    if late is None:
        late = False
        module = library._get_module_for_linking()
        defined = {fn.name: fn for fn in module.functions if not fn.is_declaration}
        for name, fn in defined.items():
            # the library's own function: the one numba wrapped for Python (the
            # functions linked into it have no wrapper there)
            if not name.startswith(_PREFIX) or "_ZN7cpython" + name[3:] not in defined:
                continue
            if any(a == b"alwaysinline" for a in fn.attributes):
                continue
            n = 0
            for block in fn.blocks:
                n += sum(1 for _ in block.instructions)
                if n >= LATE_MIN_INSTRUCTIONS:
                    late = True
                    break
            if late:
                break
        library._ase_needles_late = late
    return late


#: what of numba's and llvmlite's internals the late linking relies on; where any is
#: missing (a numba other than the 0.68 this was measured with), libraries are finalised as
#: numba has them, which is slower to compile, not different in what it computes
_NEEDS = {"CPUCodeLibrary": ("finalize", "_optimize_final_module",
                             "_get_module_for_linking"),
          "binding": ("create_new_module_pass_manager",)}


def supported():
    """Whether this numba and llvmlite have what the late linking uses."""
    try:
        from llvmlite import binding as ll
        from numba.core import codegen
    except ImportError:
        return False
    lib = getattr(codegen, "CPUCodeLibrary", None)
    return (lib is not None
            and all(hasattr(lib, name) for name in _NEEDS["CPUCodeLibrary"])
            and all(hasattr(ll, name) for name in _NEEDS["binding"])
            and hasattr(getattr(codegen, "CPUCodegen", object), "_pass_builder"))


def install():
    """Install the late linking on numba's CPU code libraries (once; nothing where
    ``supported()`` is false)."""
    if not supported():
        return
    from llvmlite import binding as ll
    from numba.core import codegen

    lib = codegen.CPUCodeLibrary
    if getattr(lib, "_ase_needles_late_link", False):
        return
    finalize = lib.finalize
    optimize = lib._optimize_final_module

    def late_finalize(self):
        late = [x for x in dict.fromkeys(self._linking_libraries) if _late(x)]
        if late:
            self._linking_libraries = [x for x in self._linking_libraries if x not in late]
        self._ase_needles_linked_late = late
        finalize(self)

    def late_optimize(self):
        optimize(self)
        late = getattr(self, "_ase_needles_linked_late", ())
        if not late:
            return
        for library in late:
            self._reload_init.update(library._reload_init)
            self._final_module.link_in(library._get_module_for_linking(), preserve=True)
        # the callees' wrappers and what the caller does not call
        pb = self._codegen._pass_builder()
        pm = ll.create_new_module_pass_manager()
        pm.add_global_dead_code_eliminate_pass()
        pm.run(self._final_module, pb)

    lib.finalize = late_finalize
    lib._optimize_final_module = late_optimize
    lib._ase_needles_late_link = True
