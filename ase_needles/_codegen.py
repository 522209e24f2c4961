"""A large compiled callee: kept out of its caller's optimisation, and its machine code
made once.

numba (``CPUCodeLibrary.finalize``) links the optimised module of every compiled function
a function calls into that function's module and runs LLVM's module pipeline over the
whole, so that LLVM can inline small callees. A callee far beyond LLVM's inlining
threshold, such as the event loop's prediction (``engine.loop._predict``, about 15,000
instructions), is not inlined anywhere: its already optimised code is only optimised
again in every caller's library (``advance``, ``initialise``), half of each one's LLVM
time, for the same code (``docs/performance.md``, "Cold start").

So the package's libraries do not link such a callee into their module before their
pipeline: their code is optimised with the small callees visible as before and the large
one as a declaration (LLVM would not have inlined it). Its machine code is then not made
again either: the caller's machine code calls the callee's symbol, which numba's JIT
engine (one MCJIT for all libraries) resolves to the callee's own library, already
finalised (``add_linking_library`` finalises a callee before its caller). The
callee's machine code was, before this, made in every caller's library too: the
prediction's three times (its own, ``advance``'s and ``initialise``'s).

numba's cache keeps one object per function, loaded on its own in a later process, so a
caller's cache entry carries the object code of every callee it resolves this way (and of
theirs: ``_Dep``, in load order), and loading the entry first loads those not yet in the
engine. A cached caller therefore never calls an undefined symbol, whatever was loaded
before it; a callee loaded twice (by its own entry and a caller's) is harmless, the engine
resolves later calls to either copy of the same code. Where a callee's object code is
not at hand (a library compiled without numba's object caching), it is linked into the
caller after the caller's pipeline instead, as the previous version of this module did
for every large callee: optimised once, made into machine code in each library.

A callee is treated so if its own function is one of this package's (its mangled name),
is not ``alwaysinline`` and has at least ``LATE_MIN_INSTRUCTIONS``; every other library
is finalised by numba as before.

A large callee compiled with ``forceinline`` may name the callers LLVM inlines it into
(``inline_only_into``: the event loop's prediction, into ``advance``). Every other caller
calls its machine code as above. Its callers link it only after their own pipeline and
inline it then (LLVM's always-inliner, then SROA, instcombine and simplifycfg for the
arguments, now plain values, and the branches on constant ones), so that its already
optimised code is not optimised again in theirs. Without this numba linked it into every
caller before the pipeline, and the prediction was optimised and made into machine code
in its own library, ``advance``'s, ``initialise``'s and (driven scenes) ``drive``'s.

Also: numba runs its function passes over every function of a module, making a pass
builder and a pass manager for each, declarations included (1,100 of them against 125
definitions in the main job); here over the definitions only, the same passes.

And no machine code for a library nothing calls (``_only_linked``): numba adds every
library to its JIT engine and makes its machine code, but a function of this package
compiled without a Python wrapper (``_wrappers``), below ``LATE_MIN_INSTRUCTIONS`` or
``alwaysinline``, and not registered by ``inline_only_into``, is only ever linked into
its callers as optimised IR, where LLVM inlines it or makes a copy of its own; its own
machine code was never run (0.8 s of a cold main job's CPU for about 60 such
libraries). Such a library is finalised without the engine, and numba's cache stores its
IR (``IR_KIND``: the module callers link) instead of object code. Should anything ask
for the address of one of its functions, its machine code is made then. The numba
environment of such a function (``set_env``), a global its code reads only to make
Python objects (dynamic exceptions), is set once a caller's module defines it in the
engine.

Installed with the cache locator when numba is imported (``_cache._install_locator``).
"""

#: own functions of at least this many LLVM instructions are kept out of the caller's
#: pipeline and machine code: far above what LLVM's inliner takes (a cost threshold of
#: 250 at O3, about 50 instructions), so LLVM inlined none of them before either
LATE_MIN_INSTRUCTIONS = 2000
#: the mangled prefix of this package's functions (``_ZN`` and the length of the name)
_PREFIX = "_ZN11ase_needles"


#: an inlined callee's mangled prefix -> those of the only callers it is inlined into
#: (``inline_only_into``)
_INLINED_ONLY_INTO = {}


def _mangled(func):
    """The mangled prefix of the compiled ``func`` of this package (``_ZN``, then every
    part of its qualified name after its length)."""
    parts = f"{func.__module__}.{func.__qualname__}".split(".")
    return "_ZN" + "".join(f"{len(part)}{part}" for part in parts)


def _is(name, prefix):
    """Whether the mangled ``name`` is that of the function of mangled prefix ``prefix``
    (then come its ABI tags, ``B``, or the end of the name, ``E``)."""
    return name.startswith(prefix) and name[len(prefix):len(prefix) + 1] in ("B", "E")


def inline_only_into(callee, callers):
    """Let LLVM inline ``callee`` (compiled with ``forceinline``) only into ``callers``
    (Python functions of this package); every other caller calls the callee's own
    machine code, as it calls a large callee (``_late``), instead of optimising and
    making machine code for a copy of its own."""
    _INLINED_ONLY_INTO[_mangled(callee)] = tuple(_mangled(f) for f in callers)


def _own_names(library):
    """The functions ``library`` defines before anything is linked into it."""
    return [fn.name for fn in library._final_module.functions if not fn.is_declaration]


def _inline_callers(callee):
    """The mangled prefixes of the only callers that ``callee`` (a finalised library) is
    inlined into, or ``None`` for a callee not registered by ``inline_only_into``."""
    callers = getattr(callee, "_ase_needles_inlined_only_into", False)
    if callers is False:
        callers = None
        for name in _defined(callee._get_module_for_linking()):
            for prefix, into in _INLINED_ONLY_INTO.items():
                if _is(name, prefix):
                    callers = into
        callee._ase_needles_inlined_only_into = callers
    return callers


def _inlined_here(library, callee):
    """Whether ``library``, a caller being finalised, inlines ``callee``
    (``inline_only_into``): ``True``, ``False`` (it calls the callee's machine code
    instead) or ``None`` (``callee`` is not registered)."""
    if not _INLINED_ONLY_INTO:
        return None
    callers = _inline_callers(callee)
    if callers is None:
        return None
    return any(_is(name, prefix) for name in _own_names(library) for prefix in callers)


def _late(library):
    """Whether ``library`` (finalised) is kept out of its callers' pipelines."""
    late = getattr(library, "_ase_needles_late", None)
    if late is None:
        late = False
        module = library._get_module_for_linking()
        defined = {fn.name: fn for fn in module.functions if not fn.is_declaration}
        own = getattr(library, "_ase_needles_own", None)
        for name, fn in defined.items():
            # the library's own function: the one its dispatcher named (``_wrappers``),
            # else the one numba wrapped for Python (the functions linked into it have
            # no wrapper there)
            if not name.startswith(_PREFIX):
                continue
            if own is not None and name != own:
                continue
            if own is None and "_ZN7cpython" + name[3:] not in defined:
                continue
            if any(a == b"alwaysinline" for a in fn.attributes):
                continue
            if _size_at_least(fn, LATE_MIN_INSTRUCTIONS):
                late = True
                break
        library._ase_needles_late = late
    return late


#: what of numba's and llvmlite's internals this relies on; where any is missing (a numba
#: other than the 0.68 this was measured with), libraries are finalised as numba has them,
#: which is slower to compile, not different in what it computes
_NEEDS = {"CPUCodeLibrary": ("finalize", "_optimize_final_module", "_get_module_for_linking",
                             "_optimize_functions",
                             "serialize_using_object_code", "_unserialize",
                             "enable_object_caching", "_set_compiled_object",
                             "_finalize_final_module"),
          "JitEngine": ("is_symbol_defined", "_load_defined_symbols"),
          "JITCodeLibrary": ("get_pointer_to_function",),
          "JITCPUCodegen": ("set_env",),
          "binding": ("create_new_module_pass_manager",)}
#: the cache entries of libraries that call other libraries' machine code (numba's own
#: kinds are ``"object"`` and ``"bitcode"``)
KIND = "ase_needles-object"
#: inside a ``KIND`` entry: a library without machine code, its module for linking as
#: bitcode (``_only_linked``)
IR_KIND = "ase_needles-ir"
#: numba's prefix of the symbols of recursive calls, resolved in the engine
_UNRESOLVED = ".numba.unresolved$"


def supported():
    """Whether this numba and llvmlite have what this module uses."""
    try:
        from llvmlite import binding as ll
        from numba.core import codegen
    except ImportError:
        return False
    lib = getattr(codegen, "CPUCodeLibrary", None)
    engine = getattr(codegen, "JitEngine", None)
    return (lib is not None and engine is not None
            and all(hasattr(lib, name) for name in _NEEDS["CPUCodeLibrary"])
            and all(hasattr(engine, name) for name in _NEEDS["JitEngine"])
            and all(hasattr(getattr(codegen, cls, object), name)
                    for cls in ("JITCodeLibrary", "JITCPUCodegen") for name in _NEEDS[cls])
            and all(hasattr(ll, name) for name in _NEEDS["binding"])
            and all(hasattr(getattr(codegen, "CPUCodegen", object), name)
                    for name in ("_pass_builder", "_function_pass_manager")))


class _Dep:
    """The machine code of a large callee that a library calls: ``symbols``, what it
    defines (its own function first), and ``obj``, its object code."""

    __slots__ = ("symbols", "obj")

    def __init__(self, symbols, obj):
        self.symbols = tuple(symbols)
        self.obj = obj


def _defined(module):
    names = [f.name for f in module.functions if not f.is_declaration]
    names += [g.name for g in module.global_variables if not g.is_declaration]
    return names


def _dep_of(library):
    """``library``'s own machine code as a ``_Dep``, or ``None`` where its object code
    is not kept (then it is linked late instead)."""
    dep = getattr(library, "_ase_needles_dep", None)
    if dep is None:
        obj = getattr(library, "_ase_needles_object", None)
        if obj is None and getattr(library, "_object_caching_enabled", False):
            obj = library._compiled_object
        if obj is None:
            return None
        dep = _Dep(_defined(library._get_module_for_linking()), obj)
        library._ase_needles_dep = dep
    return dep


def _deps(library):
    """The ``_Dep`` of every callee ``library`` calls across libraries, in load order."""
    return getattr(library, "_ase_needles_deps", ())


def _load(codegen, name, deps):
    """Load into the JIT engine the machine code of ``deps`` that it does not hold yet
    (before a cached library that calls it); return the libraries that hold it."""
    engine = codegen._engine
    held = []
    for k, dep in enumerate(deps):
        if all(engine.is_symbol_defined(s) for s in dep.symbols):
            continue
        library = codegen.create_library(f"{name}.callee{k}")
        library.enable_object_caching()
        library._set_compiled_object(dep.obj)
        library._finalize_final_module()
        engine._defined_symbols.update(dep.symbols)
        held.append(library)
    return held


def _size_at_least(fn, n):
    """Whether the LLVM function ``fn`` has at least ``n`` instructions."""
    count = 0
    for block in fn.blocks:
        count += sum(1 for _ in block.instructions)
        if count >= n:
            return True
    return False


def _only_linked(library):
    """Whether nothing calls the machine code of ``library`` (being finalised): its own
    functions (``_ase_needles_before``, what it defined before anything was linked into
    it) are this package's, without a Python or C wrapper, small or ``alwaysinline``
    (its callers link them, ``_late``), not inlined only into some callers
    (``inline_only_into``: the others call it), and make no recursive calls (which
    numba resolves in the engine)."""
    names = getattr(library, "_ase_needles_before", None)
    if not names or not any(n.startswith(_PREFIX) for n in names):
        return False
    if any(n.startswith(("_ZN7cpython", "cfunc")) for n in names):
        return False
    if any(_is(n, prefix) for n in names for prefix in _INLINED_ONLY_INTO):
        return False
    module = library._final_module
    if any(g.name.startswith(_UNRESOLVED) for g in module.global_variables):
        return False
    for name in names:
        if not name.startswith(_PREFIX):
            continue
        fn = module.get_function(name)
        if (not any(a == b"alwaysinline" for a in fn.attributes)
                and _size_at_least(fn, LATE_MIN_INSTRUCTIONS)):
            return False
    return True


def _finalize_unloaded(library):
    """Finalise ``library`` as numba's ``_finalize_final_module`` does, without adding
    it to the JIT engine (no machine code)."""
    library._finalize_dynamic_globals()
    library._verify_declare_only_symbols()
    library._ase_needles_unloaded = True
    library._finalized = True


def _set_pending_envs(codegen, set_env):
    """Set the environments that wait for their global to be defined in the engine."""
    pending = getattr(codegen, "_ase_needles_envs", None)
    if not pending:
        return
    engine = codegen._engine
    for name in [n for n in pending if engine.is_symbol_defined(n)]:
        set_env(codegen, name, pending.pop(name))


def install():
    """Install the treatment of large callees on numba's CPU code libraries (once;
    nothing where ``supported()`` is false)."""
    if not supported():
        return
    from llvmlite import binding as ll
    from numba.core import codegen

    lib = codegen.CPUCodeLibrary
    if getattr(lib, "_ase_needles_late_link", False):
        return
    finalize = lib.finalize
    optimize = lib._optimize_final_module
    serialize = lib.serialize_using_object_code
    unserialize = lib._unserialize.__func__
    finalize_final_module = lib._finalize_final_module
    get_pointer = codegen.JITCodeLibrary.get_pointer_to_function
    set_env = codegen.JITCPUCodegen.set_env

    def late_finalize(self):
        self._ase_needles_before = _own_names(self)
        linking = list(dict.fromkeys(self._linking_libraries))
        here = {x: _inlined_here(self, x) for x in linking}
        late = [x for x in linking if _late(x) or here[x] is False]
        called = [x for x in late if _dep_of(x) is not None]
        # inlined after the pipeline (``inline_only_into``): optimised in their own
        # library, not again here
        inlined = [x for x in linking if here[x]]
        if late or inlined:
            self._linking_libraries = [x for x in self._linking_libraries
                                       if x not in late and x not in inlined]
        # linked after the pipeline: the large callees whose machine code is not at hand
        self._ase_needles_linked_late = [x for x in late if x not in called]
        self._ase_needles_inlined_late = inlined
        # what this library's machine code calls: the large callees, and what they and
        # the libraries linked into this one call in turn
        deps = {}
        for x in linking:
            for dep in _deps(x):
                deps[id(dep)] = dep
            if x in called:
                dep = _dep_of(x)
                deps[id(dep)] = dep
        self._ase_needles_deps = tuple(deps.values())
        # the callees stay alive (their machine code is in the engine regardless)
        self._ase_needles_callees = called
        finalize(self)

    def late_optimize(self):
        optimize(self)
        late = getattr(self, "_ase_needles_linked_late", ())
        inlined = getattr(self, "_ase_needles_inlined_late", ())
        if not late and not inlined:
            return
        for library in (*late, *inlined):
            self._reload_init.update(library._reload_init)
            self._final_module.link_in(library._get_module_for_linking(), preserve=True)
        pb = self._codegen._pass_builder()
        pm = ll.create_new_module_pass_manager()
        if inlined:
            # the optimised callee into its call site, and the arguments' passing (now
            # plain values) and the branches on constant arguments folded
            pm.add_always_inliner_pass()
            pm.add_sroa_pass()
            pm.add_instruction_combine_pass()
            pm.add_simplify_cfg_pass()
        # the callees' wrappers and what the caller does not call
        pm.add_global_dead_code_eliminate_pass()
        pm.run(self._final_module, pb)

    def finalize_final_module_if_called(self):
        if _only_linked(self):
            _finalize_unloaded(self)
            return
        finalize_final_module(self)
        # the environments of the libraries linked into this one, now defined here
        _set_pending_envs(self._codegen, set_env)

    def pointer_made_on_demand(self, name):
        self._ensure_finalized()
        if getattr(self, "_ase_needles_unloaded", False) and name in _defined(self._final_module):
            # its machine code, now that something asks for it
            self._ase_needles_unloaded = False
            finalize_final_module(self)
            _set_pending_envs(self._codegen, set_env)
        return get_pointer(self, name)

    def set_env_when_defined(self, env_name, env):
        if self._engine.is_symbol_defined(env_name):
            return set_env(self, env_name, env)
        # a library without machine code: its global is defined when a caller's is
        if not hasattr(self, "_ase_needles_envs"):
            self._ase_needles_envs = {}
        self._ase_needles_envs[env_name] = env

    def serialize_with_callees(self):
        if getattr(self, "_ase_needles_unloaded", False):
            state = (self.name, IR_KIND, self._get_module_for_linking().as_bitcode())
        else:
            state = serialize(self)
        deps = _deps(self)
        name, kind, data = state
        if not deps and kind != IR_KIND:
            return state
        return (name, KIND, (kind, data, tuple((d.symbols, d.obj) for d in deps)))

    def unserialize_with_callees(cls, codegen, state):
        name, kind, data = state
        if kind != KIND:
            self = unserialize(cls, codegen, state)
            deps, held = (), []
        else:
            kind, data, saved = data
            deps = tuple(_Dep(symbols, obj) for symbols, obj in saved)
            held = _load(codegen, name, deps)
            if kind == IR_KIND:
                self = codegen.create_library(name)
                # the module callers link (its functions already ``linkonce_odr``)
                self._final_module = self._shared_module = ll.parse_bitcode(data)
                _finalize_unloaded(self)
            else:
                self = unserialize(cls, codegen, (name, kind, data))
        self._ase_needles_deps = deps
        self._ase_needles_callees = held
        if kind == "object" and any(n.startswith(_PREFIX) for n in _defined(self._shared_module)):
            # numba lets go of a loaded library's object code; a caller compiled later
            # needs it (``_dep_of``)
            self._ase_needles_object = data[0]
        return self

    def optimize_definitions(self, ll_module):
        # numba makes a pass builder and a function pass manager for every function
        # of the module, declarations too (in the main job 1,100 declarations against
        # 125 definitions): nothing to optimise in a declaration
        ll_module.data_layout = self._codegen._data_layout
        for func in ll_module.functions:
            if func.is_declaration:
                continue
            fpm, pb = self._codegen._function_pass_manager()
            with self._recorded_timings.record(f"Function passes on {func.name!r}", pb):
                fpm.run(func, pb)

    lib.finalize = late_finalize
    lib._finalize_final_module = finalize_final_module_if_called
    codegen.JITCodeLibrary.get_pointer_to_function = pointer_made_on_demand
    codegen.JITCPUCodegen.set_env = set_env_when_defined
    lib._optimize_functions = optimize_definitions
    lib._optimize_final_module = late_optimize
    lib.serialize_using_object_code = serialize_with_callees
    lib._unserialize = classmethod(unserialize_with_callees)
    lib._ase_needles_late_link = True
