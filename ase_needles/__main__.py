"""``python -m ase_needles``: the version, and those of the libraries it runs on.

``--version`` prints ``ase_needles <version>``; ``info`` (the default) adds Python,
ASE, NumPy, numba, SciPy and MDAnalysis, what a bug report needs.
"""

import argparse
import platform
import sys
from importlib import metadata

from . import __version__

#: libraries whose versions ``info`` reports
LIBRARIES = ("ase", "numpy", "numba", "scipy", "MDAnalysis")


def _installed(name):
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def main(argv=None):
    """Run the command line; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m ase_needles",
        description="Event-driven dynamics of inelastic hard needles and spheres for ASE.")
    parser.add_argument("--version", action="version",
                        version=f"ase_needles {__version__}")
    parser.add_argument("command", nargs="?", default="info", choices=["info"],
                        help="info: versions of ase_needles, Python and its libraries")
    parser.parse_args(argv)
    # read from the installed metadata: importing the libraries would take seconds
    print(f"ase_needles {__version__}")
    print(f"python {platform.python_version()}")
    for name in LIBRARIES:
        print(f"{name} {_installed(name)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
