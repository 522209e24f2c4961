"""numba's compiler flags compared and hashed cheaply, with the same results.

numba keeps the implementations of an ``@overload`` per argument types and compiler
flags (``templates._OverloadFunctionTemplate._get_impl``), so every typing of a call to
an overloaded function (numba's own ``min``, ``max``, ``np.*``, the package's
``image_position`` ...) hashes the current flags and compares them with the cached
ones. Both build a dictionary of all forty-odd options through their properties
(``TargetConfig.values``): 52,000 such calls, 0.5 s of a cold main job's CPU
(``docs/performance.md``, "Cold start").

The hash is that of the sorted option names (``sorted`` of a dictionary sorts its
keys), the same for every flags object of a class: made once per class here. Two flags
of one class whose set options are equal are equal (their values, set or default, are
then the same); otherwise their values are compared as numba does, read from the
options set and the defaults directly rather than through the properties.

Installed with the cache locator when numba is imported (``_cache._install_locator``).
"""

#: what of numba's ``TargetConfig`` this relies on
_NEEDS = ("__hash__", "__eq__", "values", "options")


def install():
    """Install the cheaper ``__hash__`` and ``__eq__`` on numba's ``TargetConfig``
    (once; nothing where it lacks what they use)."""
    try:
        from numba.core.targetconfig import TargetConfig
    except ImportError:
        return
    if (not all(hasattr(TargetConfig, n) for n in _NEEDS)
            or "_values" not in getattr(TargetConfig, "__slots__", ())
            or getattr(TargetConfig.__hash__, "_ase_needles", False)):
        return
    eq = TargetConfig.__eq__
    hashes = {}

    def hash_per_class(self):
        cls = type(self)
        h = hashes.get(cls)
        if h is None:
            # numba's: the hash of the sorted keys of ``values()``, its options' names
            h = hashes[cls] = hash(tuple(sorted(self.values())))
        return h

    def eq_set_options_first(self, other):
        if type(other) is not type(self):
            return eq(self, other)
        mine, theirs = self._values, other._values
        if mine == theirs:
            return True
        # what the options' properties return: the value set, else the default
        return all(mine.get(k, o.default) == theirs.get(k, o.default)
                   for k, o in type(self).options.items())

    hash_per_class._ase_needles = True
    TargetConfig.__hash__ = hash_per_class
    TargetConfig.__eq__ = eq_set_options_first
