"""ase_needles: event-driven dynamics of inelastic hard needles and spheres for ASE."""

from .scene import needle_gas, scene_kind, sphere_gas

__version__ = "0.1.0"
__all__ = ["needle_gas", "sphere_gas", "scene_kind", "__version__"]
