"""``_wrappers``: a function compiled for a compiled caller has no Python wrapper, and a
call of it from Python still works (the dispatcher compiles it again with its
wrapper), cold and from the cache; what Python calls in a run of the engine is compiled
once, with its wrapper."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import ase_needles

PACKAGE = Path(ase_needles.__file__).parent

#: argv[1]: "scene" (200 needles, 300 collisions), "calls" (the small kernels called
#: from Python) or both, in that order; prints what was compiled twice, the scene's
#: CRC-32 of positions and momenta, which of the kernels had no Python entry point before
#: their call, and what their calls returned next to their Python functions' results
RUN = r"""
import json, sys, zlib
import numpy as np
from ase_needles import EventDrivenDynamics, needle_gas, _wrappers, vec
from ase_needles.models import needle_kernels as nk
out = {}


def flat(x):
    if isinstance(x, (tuple, list, np.ndarray)):
        return [v for y in x for v in flat(y)]
    return [float(x)]


if "scene" in sys.argv[1]:
    atoms = needle_gas(200, 0.72, seed=1)
    EventDrivenDynamics(atoms, 1.0, progress=False, restitution=0.8).run_until(collisions=300)
    out["crc"] = zlib.crc32(atoms.positions.tobytes() + atoms.get_momenta().tobytes())
    out["after_scene"] = list(_wrappers.rewrapped)
if "calls" in sys.argv[1]:
    a, b, c = (0.3, -1.25, 2.0), (1.5, 0.75, -0.5), (0.1, 0.2, 0.7)
    m = np.arange(12.0).reshape(2, 6)[:, ::2]  # not contiguous: the engine's layout A
    calls = [("dot", vec.dot, (a, b)), ("cross", vec.cross, (a, b)),
             ("add", vec.add, (a, b)), ("sub", vec.sub, (a, b)),
             ("norm", vec.norm, (a,)), ("scale", vec.scale, (0.5, a)),
             ("axpy", vec.axpy, (0.5, a, b)), ("row", vec.row, (m, 1)),
             ("closest_points", nk.closest_points, (a, b, c)),
             ("spin", nk.spin, (a,))]
    out["bare"] = sorted(name for name, f, args in calls
                         if any(_wrappers._bare(r) for r in f.overloads.values()))
    out["calls"] = [[name, flat(f(*args)), flat(f.py_func(*args))]
                    for name, f, args in calls]
out["rewrapped"] = list(_wrappers.rewrapped)
out["supported"] = _wrappers.supported()
print(json.dumps(out))
"""


def run(folder, what):
    done = subprocess.run([sys.executable, "-c", RUN, what], capture_output=True,
                          text=True, cwd=folder)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def check_calls(out):
    for name, compiled, python in out["calls"]:
        assert compiled == python, name


@pytest.mark.slow
def test_kernels_compiled_without_wrapper_called_from_python(tmp_path):
    """Cold: the scene compiles its entry points once (with their wrappers) and its
    kernels without; then the kernels called from Python give what their Python
    functions give, each compiled once more. Warm, in a fresh copy's second process:
    the same from the cache (the kernels' entries without wrappers), and the scene's
    trajectory is the cold one."""
    shutil.copytree(PACKAGE, tmp_path / "ase_needles",
                    ignore=shutil.ignore_patterns("__pycache__"))
    cold = run(tmp_path, "scene,calls")
    assert cold["after_scene"] == []
    check_calls(cold)
    if not cold["supported"]:
        return
    # all compiled for the needles' prediction and collision rule, none with a wrapper
    assert cold["bare"] == sorted(name for name, _, _ in cold["calls"])
    # each compiled once more (with the kernels their Python functions call)
    kernels = ("closest_points", "spin")
    called = {f"ase_needles.{'models.needle_kernels' if c[0] in kernels else 'vec'}.{c[0]}"
              for c in cold["calls"]}
    assert called <= set(cold["rewrapped"])
    assert len(set(cold["rewrapped"])) == len(cold["rewrapped"])
    # their cache entries now hold the wrapped ones: nothing compiled twice
    again = run(tmp_path, "calls")
    assert again["rewrapped"] == [] and again["bare"] == []
    check_calls(again)

    fresh = tmp_path / "fresh"
    shutil.copytree(PACKAGE, fresh / "ase_needles", ignore=shutil.ignore_patterns("__pycache__"))
    first = run(fresh, "scene")
    assert first["rewrapped"] == [] and first["crc"] == cold["crc"]
    # the kernels loaded from their cache entries without wrappers, called from Python
    warm = run(fresh, "calls")
    assert warm["bare"] == []  # not loaded before their first call
    assert called <= set(warm["rewrapped"])
    assert len(set(warm["rewrapped"])) == len(warm["rewrapped"])
    check_calls(warm)
    assert run(fresh, "scene")["crc"] == cold["crc"]
