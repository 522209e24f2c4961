"""No Python wrapper for a compiled function that only compiled code calls.

numba lowers, optimises and makes machine code for a Python-callable wrapper of every
compiled function (unboxing each argument, the named tuples of arrays of the engine
field by field, and boxing the result), whether or not Python ever calls it. In the
main job Python calls a handful of the package's functions (``advance``,
``initialise``, ...); the other fifty or so are compiled because a compiled caller's
type inference asked for them, and their wrappers were a sixth of a cold start's
lowering (``docs/performance.md``, "Cold start").

So a function of this package compiled for a compiled caller (numba's
``get_call_template``) is compiled with numba's ``no_cpython_wrapper``. Such a
compilation has no Python entry point: numba would still hand its null address to the
dispatcher's table of Python entry points, and a call from Python would jump to it. So
the overload stays out of that table; a call from Python goes to the dispatcher's
Python path (``_compile_for_args``), which compiles the function again with its wrapper
(bypassing the cache, whose entry has none, and saving the wrapped one in its place),
and calls that. A function called from Python first is compiled with its wrapper as
before and serves compiled callers too. The machine code compiled callers call is the
same either way: the wrapper only calls it.

Installed with the cache locator when numba is imported (``_cache._install_locator``).
"""

#: the module prefix of the functions treated so
_PACKAGE = "ase_needles"
#: what of numba's dispatcher this relies on; where any is missing (a numba other than
#: the 0.68 this was measured with) every function keeps its wrapper
_NEEDS = ("get_call_template", "_compile_for_args", "add_overload", "_insert")

#: how many functions were compiled a second time because Python called a function
#: first compiled without its wrapper (read by the tests: the main job's entry points
#: are called from Python first, so it is 0 there)
rewrapped = []


def _ours(dispatcher):
    module = getattr(dispatcher.py_func, "__module__", None) or ""
    return module == _PACKAGE or module.startswith(_PACKAGE + ".")


def _bare(cres):
    """Whether the compilation ``cres`` has no Python entry point."""
    name = cres.fndesc.llvm_cpython_wrapper_name
    return not cres.objectmode and cres.library.get_pointer_to_function(name) == 0


def supported():
    """Whether this numba's dispatcher has what this module uses."""
    from numba.core import dispatcher

    return all(hasattr(dispatcher.Dispatcher, n) for n in _NEEDS)


def install():
    """Install the treatment on numba's dispatcher class (once; nothing where
    ``supported()`` is false)."""
    from numba.core import dispatcher, sigutils

    d = dispatcher.Dispatcher
    if not supported() or getattr(d, "_ase_needles_wrappers", False):
        return
    get_call_template = d.get_call_template
    compile_for_args = d._compile_for_args
    add_overload = d.add_overload

    def call_template_for_compiled_caller(self, args, kws):
        compiler = getattr(self, "_compiler", None)
        options = getattr(compiler, "targetoptions", None)
        if (not _ours(self) or options is None or "no_cpython_wrapper" in options
                or options.get("inline", "never") != "never"):
            return get_call_template(self, args, kws)
        # the compiler reads its options when it compiles; another object, so that the
        # dispatcher's own options (shared with the decorator's other functions) stay
        compiler.targetoptions = dict(options, no_cpython_wrapper=True)
        try:
            return get_call_template(self, args, kws)
        finally:
            compiler.targetoptions = options

    def add_overload_without_bare_entry(self, cres):
        if not _ours(self):
            return add_overload(self, cres)
        # the library's own function, for ``_codegen`` (which told it apart by its
        # wrapper before)
        cres.library._ase_needles_own = cres.fndesc.mangled_name
        if _bare(cres):
            # compiled callers find it here; Python calls go through _compile_for_args
            self.overloads[tuple(cres.signature.args)] = cres
            return
        add_overload(self, cres)

    def compile_for_args_with_wrapper(self, *args, **kws):
        entry = compile_for_args(self, *args, **kws)
        if not _ours(self):
            return entry
        for sig, cres in list(self.overloads.items()):
            if cres.entry_point is entry and _bare(cres):
                return _rewrap(self, sig)
        return entry

    def _rewrap(self, sig):
        from numba.core.compiler_lock import global_compiler_lock

        with global_compiler_lock:
            args, return_type = sigutils.normalize_signature(sig)
            cres = self._compiler.compile(args, return_type)
            self.targetctx.insert_user_function(cres.entry_point, cres.fndesc,
                                                [cres.library])
            add_overload(self, cres)
            self._cache.save_overload(sig, cres)
            rewrapped.append(f"{self.py_func.__module__}.{self.py_func.__qualname__}")
        return cres.entry_point

    d.get_call_template = call_template_for_compiled_caller
    d.add_overload = add_overload_without_bare_entry
    d._compile_for_args = compile_for_args_with_wrapper
    d._ase_needles_wrappers = True
