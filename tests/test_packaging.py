"""The package as a new user and a maintainer meet it: what ``import ase_needles`` loads,
the MDAnalysis reader's registration, ``python -m ase_needles``, and numba's cache
following source edits (``ase_needles/_cache.py``)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import ase_needles
from ase_needles import _cache
from ase_needles.__main__ import LIBRARIES

PACKAGE = Path(ase_needles.__file__).parent
HEAVY = ("numba", "scipy", "MDAnalysis", "matplotlib", "ase", "tqdm")


def run_python(code, cwd=None, env=None):
    """Run ``code`` in a fresh interpreter; its last printed line, parsed as JSON."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=cwd, env=env, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_import_loads_no_heavy_module():
    loaded = run_python(
        "import sys, json, ase_needles\n"
        f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    assert loaded == []


def test_public_names_load_on_first_use():
    got = run_python(
        "import sys, json, ase_needles\n"
        "from ase_needles import EventDrivenDynamics, needle_gas, theory\n"
        "print(json.dumps([EventDrivenDynamics.__module__, needle_gas.__module__,\n"
        "                  theory.__name__, 'MDAnalysis' in sys.modules,\n"
        "                  sorted(set(ase_needles.__all__) - set(dir(ase_needles)))]))")
    assert got == ["ase_needles.dynamics", "ase_needles.models.needles",
                   "ase_needles.theory", False, []]


def test_every_public_name_loads_first_in_a_fresh_process():
    # each module may be a user's first import (``analysis`` and ``statistics`` import
    # each other's names: importing ``statistics`` first once failed on the cycle)
    names = sorted(ase_needles._LAZY)
    code = ("import json, sys\n"
            "from ase_needles import __getattr__ as get\n"
            "name = sys.argv[1]\n"
            "print(json.dumps(type(get(name)).__name__))")
    for name in names:
        out = subprocess.run([sys.executable, "-c", code, name], capture_output=True,
                             text=True)
        assert out.returncode == 0, (name, out.stderr[-2000:])


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no_such_thing"):
        ase_needles.no_such_thing  # noqa: B018


@pytest.mark.parametrize("order", ["ase_needles first", "MDAnalysis first"])
def test_mdanalysis_reader_registered_either_order(order):
    first, second = ("ase_needles", "MDAnalysis")
    if order == "MDAnalysis first":
        first, second = second, first
    got = run_python(
        f"import json, sys, {first}, {second}\n"
        "from MDAnalysis import _PARSERS, _READERS\n"
        "print(json.dumps(['EXTXYZ' in _READERS, 'EXTXYZ' in _PARSERS,\n"
        "                  'ase_needles.mda' in sys.modules]))")
    assert got == [True, True, True]


def test_mdanalysis_submodule_import_registers_too():
    got = run_python(
        "import json, ase_needles\n"
        "from MDAnalysis.coordinates import base\n"
        "from MDAnalysis import _READERS\n"
        "print(json.dumps('EXTXYZ' in _READERS))")
    assert got is True


def test_version_from_the_command_line():
    out = subprocess.run([sys.executable, "-m", "ase_needles", "--version"],
                         capture_output=True, text=True, check=True).stdout
    assert out.strip() == f"ase_needles {ase_needles.__version__}"
    info = subprocess.run([sys.executable, "-m", "ase_needles"], capture_output=True,
                          text=True, check=True).stdout.splitlines()
    assert info[0] == f"ase_needles {ase_needles.__version__}"
    assert [line.split()[0] for line in info[2:]] == list(LIBRARIES)


def test_compiled_sources_import_no_other_package_module():
    """What ``_cache.COMPILED`` leaves out of the stamp cannot reach compiled code (the
    cache's own modules aside: ``_codegen``, ``_wrappers``, ``_inlining`` and ``_flags``
    change how numba builds, links and caches a library, not what it computes; the first
    two are stamped all the same)."""
    machinery = {"ase_needles", "ase_needles._cache", "ase_needles._hooks",
                 "ase_needles._codegen", "ase_needles._inlining", "ase_needles._wrappers",
                 "ase_needles._flags"}
    allowed = set(machinery)
    for path in _cache.compiled_sources():
        rel = Path(path).relative_to(PACKAGE).with_suffix("")
        parts = [p for p in rel.parts if p != "__init__"]
        allowed.add(".".join(["ase_needles", *parts]))
    modules = sorted(allowed - machinery)
    loaded = run_python(
        "import sys, json, importlib\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('ase_needles'))))")
    assert set(loaded) <= allowed, sorted(set(loaded) - allowed)


CONTACT = (
    "import json\n"
    "from ase_needles.models import sphere_kernels as sk\n"
    "import ase_needles\n"
    "tau = sk.contact_time((2.0, 0.0, 0.0), (-1.0, 0.0, 0.0), 1.0, 0.0, 10.0)\n"
    "hits = sum(sk.contact_time.stats.cache_hits.values())\n"
    "print(json.dumps([ase_needles.__file__, tau, hits]))")


@pytest.mark.slow
def test_numba_cache_follows_an_edit_in_another_file(tmp_path):
    """Edit ``vec.dot`` in a copy of the package: ``sphere_kernels.contact_time``,
    cached with its own file unchanged, must be recompiled and give the new answer.

    Spheres 2 apart approaching at speed 1 touch (contact distance 1) at ``tau = 1``.
    With ``dot`` doubled, ``b = -4``, ``vv = 2``, ``c0 = 7``: ``disc = 2`` and
    ``tau = 7 / (sqrt(2) + 4)``.
    """
    shutil.copytree(PACKAGE, tmp_path / "ase_needles",
                    ignore=shutil.ignore_patterns("__pycache__"))
    first = run_python(CONTACT, cwd=tmp_path)
    assert Path(first[0]).parent == tmp_path / "ase_needles"
    assert first[1:] == [1.0, 0]
    assert run_python(CONTACT, cwd=tmp_path)[1:] == [1.0, 1]  # from the cache
    vec = tmp_path / "ase_needles" / "vec.py"
    old = "    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]\n"
    text = vec.read_text()
    assert text.count(old) == 1
    new = "    return 2.0 * (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])\n"
    vec.write_text(text.replace(old, new))
    edited = run_python(CONTACT, cwd=tmp_path)
    assert edited[1:] == [pytest.approx(7.0 / (2.0**0.5 + 4.0), rel=1e-15), 0]
    assert run_python(CONTACT, cwd=tmp_path)[1:] == [edited[1], 1]
