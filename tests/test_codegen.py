"""numba's cache with ``_codegen``'s calls across libraries: a cached caller carries the
machine code of the large callees it calls (the prediction ``engine.loop.predict_event``,
which ``initialise`` calls and ``advance`` inlines; the needles' pair search), so
that a later process runs the same code whatever it loads first, and gets the same
trajectory as the process that compiled it."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import ase_needles

PACKAGE = Path(ase_needles.__file__).parent

#: runs the scenes named on the command line (200 needles, 300 collisions each); prints
#: for each a CRC-32 of the final positions and momenta, whether ``advance`` came from
#: the cache, and how many libraries its machine code calls into
RUN = r"""
import json, sys, zlib
from ase_needles import EventDrivenDynamics, needle_gas, _codegen
from ase_needles.engine.loop import advance
LAWS = {"smooth": dict(restitution=0.8),
        "rough": dict(restitution=0.8, tangential_restitution=0.3)}
out = []
for law in sys.argv[1:]:
    atoms = needle_gas(200, 0.72, seed=1)
    EventDrivenDynamics(atoms, 1.0, progress=False, **LAWS[law]).run_until(collisions=300)
    crc = zlib.crc32(atoms.positions.tobytes() + atoms.get_momenta().tobytes())
    hits = sum(advance.stats.cache_hits.values())
    deps = max(len(getattr(advance.overloads[s].library, "_ase_needles_deps", ()))
               for s in advance.signatures)
    out.append([law, crc, hits, deps])
print(json.dumps([_codegen.supported(), out]))
"""


def run(folder, *laws):
    done = subprocess.run([sys.executable, "-c", RUN, *laws], capture_output=True,
                          text=True, cwd=folder)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_cached_callers_run_the_code_they_were_compiled_with(tmp_path):
    """Cold, then warm; then with the prediction's own cache entry deleted, so that the
    cached ``advance`` must load the prediction from its own entry and a newly compiled
    ``advance`` (the rough law) finds the prediction compiled again in the same process;
    then all of it warm. Every run of a law gives the trajectory of a cold run of that
    law alone."""
    shutil.copytree(PACKAGE, tmp_path / "ase_needles",
                    ignore=shutil.ignore_patterns("__pycache__"))
    supported, cold = run(tmp_path, "smooth")
    [(_, smooth, hits, deps)] = cold
    assert hits == 0
    if supported:
        assert deps >= 1  # advance calls the pair search's machine code
    _, warm = run(tmp_path, "smooth")
    assert warm == [["smooth", smooth, 1, deps]]
    cache = tmp_path / "ase_needles" / "engine" / "__pycache__"
    predictions = list(cache.glob("loop._predict_inlined-*"))
    assert predictions
    for f in predictions:
        f.unlink()
    _, mixed = run(tmp_path, "smooth", "rough")
    assert mixed[0] == ["smooth", smooth, 1, deps]
    rough = mixed[1][1]
    assert mixed[1][2] == 1  # the rough law compiled, smooth's advance from the cache
    _, again = run(tmp_path, "rough", "smooth")
    assert [x[:2] for x in again] == [["rough", rough], ["smooth", smooth]]
    assert [x[2] for x in again] == [1, 2]
    # the rough law compiled on its own, in a fresh copy
    fresh = tmp_path / "fresh"
    shutil.copytree(PACKAGE, fresh / "ase_needles", ignore=shutil.ignore_patterns("__pycache__"))
    assert run(fresh, "rough")[1] == [["rough", rough, 0, deps]]


#: a caller and a callee of this package's kind (module ``ase_needles._probe``, the
#: package's options but not cached): the callee, compiled for the caller without a
#: Python wrapper, is only linked (no machine code of its own) until its address is
#: asked for; its numba environment, which its dynamic exception reads to make the
#: exception's arguments Python objects, is set once the caller's module defines it
PROBE = r"""
import json, sys, types
import numba
import ase_needles
from ase_needles import _codegen

probe = types.ModuleType("ase_needles._probe")
sys.modules[probe.__name__] = probe
exec('''
import numba
from ase_needles.vec import JIT

OPTIONS = {**JIT, "cache": False, "_nrt": True}  # NRT: for the dynamic exception

@numba.njit(**OPTIONS)
def callee(x, n):
    if x < 0.0:
        raise ValueError("negative", n)
    return 2.0 * x

@numba.njit(**OPTIONS)
def caller(x, n):
    return callee(x, n) + 1.0
''', probe.__dict__)
out = {"supported": _codegen.supported(), "value": probe.caller(1.5, 3)}
try:
    probe.caller(-1.0, 7)
except ValueError as e:
    out["raised"] = list(e.args)
[cres] = probe.callee.overloads.values()
out["unloaded"] = getattr(cres.library, "_ase_needles_unloaded", None)
out["pointer"] = cres.library.get_pointer_to_function(cres.fndesc.mangled_name) != 0
out["unloaded_after"] = getattr(cres.library, "_ase_needles_unloaded", None)
print(json.dumps(out))
"""


def test_only_linked_library_gets_machine_code_on_demand():
    """The callee runs inside its caller (its exception's arguments too) without machine
    code of its own, and gets it when its address is asked for."""
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                          cwd=PACKAGE.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["value"] == 4.0
    assert out["raised"] == ["negative", 7]
    assert out["pointer"]
    if out["supported"]:
        assert out["unloaded"] is True
        assert out["unloaded_after"] is False
