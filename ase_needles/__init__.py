"""ase_needles: event-driven dynamics of inelastic hard needles and spheres for ASE.

Public API: the scene builders ``needle_gas`` and ``sphere_gas``, the ASE dynamics class
``EventDrivenDynamics``, trajectory I/O (``ase_needles.io``), observables
(``ase_needles.analysis``) and the kinetic theory (``ase_needles.theory``).
"""

from . import analysis, io, theory
from .dynamics import EventDrivenDynamics, mean_free_time
from .scene import needle_gas, scene_kind, sphere_gas

__version__ = "0.1.0"
__all__ = ["EventDrivenDynamics", "needle_gas", "sphere_gas", "scene_kind", "mean_free_time",
           "analysis", "io", "theory", "__version__"]
