"""Where the event loop's time goes, by source line: a sampling profile of the compiled code.

numba's machine code has no symbols that ``perf`` can see. This script runs a scene in a
child process under ``perf record``, with an empty numba cache (the loop is compiled
afresh, so the libraries still hold their LLVM modules) and ``NUMBA_DEBUGINFO=1`` (line
tables); after the warm-up the child writes ``/tmp/perf-<pid>.map`` (every compiled
function's address, which ``perf`` reads) and the object code of ``advance``,
``_predict`` and the needles' ``_search_deferred``. The parent maps every sample in
those three to its instruction (``objdump -d -l``) and prints the shares per function,
per source line, and of a few kinds of instruction.

Read the lines with care: a function numba inlines in its IR (``inline="always"``, e.g.
``trig.sincos`` and the cells' helpers) keeps its own line numbers under the *caller's*
file name (``needle_kernels.py:46-48`` inside a search are ``trig.py:46-48``, the sine
and cosine kernels); functions LLVM inlines keep their own file. A sample usually falls
on the instruction after a slow one (skid), hence the "just after" column.

Needs Linux ``perf`` and ``objdump``; compiles the loop once (a minute or two alone).

Run:  python benchmarks/profile_loop.py [--n 10000] [--collisions 300000] [--lines 40]
                                       [--model spheres] [--keep DIR]
"""

import argparse
import bisect
import collections
import os
import pickle
import re
import subprocess
import sys
import tempfile

FUNCTIONS = ("advance", "_predict", "_search_deferred")
#: kinds of instruction whose cost shows on the next one
KINDS = {"push (arguments of a call)": r"^push", "division": r"div[sp]d",
         "square root": r"sqrt[sp]d"}


def child(args, out):
    """Run the scene after a warm-up; write the perf map and the object code."""
    import gc
    import time

    from numba.core.registry import CPUDispatcher

    import ase_needles

    if args.model == "spheres":
        atoms = ase_needles.sphere_gas(args.n, packing_fraction=0.30, seed=1)
        dyn = ase_needles.EventDrivenDynamics(atoms, 1.0, restitution=1.0, progress=False)
        dyn.run_until(collisions_per_particle=2)
    else:
        atoms = ase_needles.needle_gas(args.n, density=0.72, seed=1)
        dyn = ase_needles.EventDrivenDynamics(atoms, 1.0, restitution=0.8, progress=False)
        dyn.run_until(collisions_per_particle=0.5)
    # a function linked into several libraries has a copy of its machine code in each:
    # every map entry is named after its library, so that a sample is read against
    # the object code it ran in
    symbols, tags = {}, {}

    def walk(lib):
        if id(lib) in tags:
            return
        tags[id(lib)] = f"lib{len(tags)}"
        for f in lib._final_module.functions:
            if not f.is_declaration:
                symbols[lib.get_pointer_to_function(f.name)] = f"{f.name}@{tags[id(lib)]}"
        for other in getattr(lib, "_linking_libraries", []):
            walk(other)

    objects = {}
    for obj in gc.get_objects():
        if isinstance(obj, CPUDispatcher):
            for cres in obj.overloads.values():
                walk(cres.library)
                if obj.__name__ in FUNCTIONS:
                    try:
                        blob = cres.library._get_compiled_object()
                    except RuntimeError:
                        continue  # inlined everywhere (``forceinline``): no code of its own
                    objects[obj.__name__] = (tags[id(cres.library)], blob)
    addresses = sorted(symbols)
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as fh:
        for a, b in zip(addresses, addresses[1:] + [addresses[-1] + 4096], strict=True):
            fh.write(f"{a:x} {min(b - a, 1 << 20):x} {symbols[a]}\n")
    with open(out, "wb") as fh:
        pickle.dump({"pid": os.getpid(), "objects": objects}, fh)
    start = time.process_time()
    engine = dyn.engine
    engine.advance(collisions=engine.collisions + args.collisions, max_events=10**12)
    print(f"{args.collisions} collisions in {time.process_time() - start:.2f} s CPU",
          flush=True)


def disassemble(path):
    """``(symbol -> address, [(address, 'file:line', instruction)])`` of an object file."""
    text = subprocess.run(["objdump", "-d", "-l", "--no-show-raw-insn", path],
                          capture_output=True, text=True, check=True).stdout
    symbols, instructions, line = {}, [], None
    for row in text.splitlines():
        m = re.match(r"^([0-9a-f]+) <(.*)>:", row)
        if m:
            symbols[m.group(2)] = int(m.group(1), 16)
            continue
        m = re.match(r"^(/\S+\.py):(\d+)", row)
        if m:
            line = f"{os.path.basename(m.group(1))}:{m.group(2)}"
            continue
        m = re.match(r"^\s+([0-9a-f]+):\s+(.*)", row)
        if m:
            instructions.append((int(m.group(1), 16), line, m.group(2)))
    return symbols, instructions


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000)
    parser.add_argument("--collisions", type=int, default=300_000)
    parser.add_argument("--lines", type=int, default=40)
    parser.add_argument("--model", choices=("needles", "spheres"), default="needles",
                        help="spheres: sphere_gas(n, packing_fraction=0.3, seed=1), "
                             "elastic (the scene of ab.py's spheres at --n 32000)")
    parser.add_argument("--no-lines", action="store_true",
                        help="compile without NUMBA_DEBUGINFO, the machine code that "
                             "ab.py runs (debug info changes the code's layout); "
                             "samples by function and instruction only")
    parser.add_argument("--keep", help="copy the object code of the functions here "
                                       "(to compare two versions' machine code)")
    parser.add_argument("--child")
    args = parser.parse_args(argv)
    if args.child:
        child(args, args.child)
        return
    work = tempfile.mkdtemp(prefix="profile_loop_")
    env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(work, "cache"),
               NUMBA_DEBUGINFO="0" if args.no_lines else "1")
    out = os.path.join(work, "child.pkl")
    data = os.path.join(work, "perf.data")
    subprocess.run(["perf", "record", "-F", "4000", "-o", data, sys.executable,
                    os.path.abspath(__file__), "--child", out, "--n", str(args.n),
                    "--collisions", str(args.collisions), "--model", args.model],
                   env=env, check=True)
    with open(out, "rb") as fh:
        info = pickle.load(fh)
    starts = {}
    with open(f"/tmp/perf-{info['pid']}.map") as fh:
        for row in fh:
            a, _, name = row.split(maxsplit=2)
            starts[name.strip()] = int(a, 16)
    code, owner = {}, {}
    for name, (tag, blob) in info["objects"].items():
        path = os.path.join(work, name + ".o")
        with open(path, "wb") as fh:
            fh.write(blob)
        if args.keep:
            os.makedirs(args.keep, exist_ok=True)
            with open(os.path.join(args.keep, name + ".o"), "wb") as fh:
                fh.write(blob)
        symbols, instructions = disassemble(path)
        symbols = {f"{sym}@{tag}": addr for sym, addr in symbols.items()}
        code[name] = (symbols, instructions, [a for a, _, _ in instructions])
        owner.update(dict.fromkeys(symbols, name))
    samples = subprocess.run(["perf", "script", "-i", data, "-F", "ip,sym"],
                             capture_output=True, text=True).stdout.split("\n")
    by_function, by_line, by_kind = collections.Counter(), collections.Counter(), \
        collections.Counter()
    total = 0
    for row in samples:
        parts = row.split()
        if len(parts) != 2 or parts[1] not in starts:
            continue
        ip, sym = int(parts[0], 16), parts[1]
        name = owner.get(sym)
        if name is None:
            continue
        symbols, instructions, keys = code[name]
        total += 1
        short = re.sub(r"B\d.*", "", sym.rpartition("@")[0]).split("ase_needles")[-1]
        by_function[short] += 1
        addr = symbols[sym] + ip - starts[sym]
        k = bisect.bisect_right(keys, addr) - 1
        by_line[(name, instructions[k][1])] += 1
        for kind, pattern in KINDS.items():
            if k > 0 and re.search(pattern, instructions[k - 1][2]):
                by_kind[kind] += 1
    print(f"{total} samples in the code of {', '.join(FUNCTIONS)} (and what they inline "
          "or call in their own libraries)")
    for name, count in by_function.most_common():
        print(f"  {100 * count / total:5.1f}%  {name}")
    print("instructions just after:")
    for kind, count in by_kind.most_common():
        print(f"  {100 * count / total:5.1f}%  {kind}")
    print("source lines:")
    for (name, line), count in by_line.most_common(args.lines):
        print(f"  {100 * count / total:5.2f}%  {name:18s} {line}")


if __name__ == "__main__":
    main()
