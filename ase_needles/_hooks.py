"""Running code right after a third-party package is imported, without importing it.

Two things must happen before a heavy dependency is used, and ``import ase_needles``
should not import the dependency to do them:

- MDAnalysis picks readers from a registry that its reader metaclass fills when a reader
  class is defined, so ``ase_needles.mda`` must be imported before a ``Universe`` is
  opened; importing it imports MDAnalysis (about 1.5 s here);
- numba must know the package's cache locator (``_cache``) before the first of our
  functions with ``cache=True`` is decorated.

``after_import(name, callback)`` runs ``callback()`` at once if ``name`` is imported
already; otherwise a finder at the head of ``sys.meta_path`` waits for ``import name``
(which ``import name.anything`` triggers too), lets the ordinary finders and loader do
the import, and calls ``callback()`` right after the package's ``__init__`` has run,
before control returns to the importer. The finder answers for that one name only and
removes itself once it has.
"""

import importlib
import sys

# duck-typed finder and loader (``importlib.abc`` would import ``importlib.resources``,
# which costs more than all the rest of ``import ase_needles``)


class _ThenCall:
    """Wraps a package's own loader: runs it, then the callback."""

    def __init__(self, loader, callback):
        self._loader = loader
        self._callback = callback

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module):
        self._loader.exec_module(module)
        self._callback()

    def __getattr__(self, name):
        # anything else a loader may be asked (is_package, get_resource_reader, ...)
        return getattr(self._loader, name)


class _AfterImport:
    def __init__(self, name, callback):
        self.name = name
        self.callback = callback

    def find_spec(self, name, path=None, target=None):
        if name != self.name:
            return None
        sys.meta_path.remove(self)
        for finder in sys.meta_path:  # what the import would have found without us
            find = getattr(finder, "find_spec", None)
            spec = find(name, path, target) if find is not None else None
            if spec is not None:
                break
        else:
            return None
        if spec.loader is None:
            return spec
        spec.loader = _ThenCall(spec.loader, self.callback)
        return spec


def after_import(name, callback):
    """Call ``callback()`` now if the top-level package ``name`` is imported, else right
    after it is."""
    if name in sys.modules:
        callback()
        return
    if not any(isinstance(f, _AfterImport) and f.name == name and f.callback is callback
               for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterImport(name, callback))


def register_mda_reader():
    """Import ``ase_needles.mda`` (which registers its reader and topology parser with
    MDAnalysis)."""
    importlib.import_module(".mda", __package__)
