"""ase_needles: event-driven dynamics of inelastic hard needles and spheres for ASE.

Public API: the scene builders ``needle_gas`` and ``sphere_gas``, the ASE dynamics class
``EventDrivenDynamics``, trajectory I/O (``ase_needles.io``), the MDAnalysis reader of
the trajectories (``ase_needles.mda``, registered on import), observables and the
hydrodynamic analysis (``ase_needles.analysis``), their figures (``ase_needles.plots``)
and the kinetic theory (``ase_needles.theory``).
"""

from . import analysis, io, mda, plots, theory
from .dynamics import EventDrivenDynamics, mean_free_time
from .scene import needle_gas, scene_kind, sphere_gas

__version__ = "0.1.0"
__all__ = ["EventDrivenDynamics", "needle_gas", "sphere_gas", "scene_kind", "mean_free_time",
           "analysis", "io", "mda", "plots", "theory", "__version__"]
