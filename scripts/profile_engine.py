"""Profile the compiled trajectory engine with Linux ``perf``, by function and by instruction.

numba's machine code has no symbols that ``perf`` can see. This script compiles everything afresh
(a temporary numba cache, so the compiled libraries are in memory), writes ``/tmp/perf-<pid>.map``
naming every compiled function, and dumps the machine code of the engine's hottest functions so
samples can be read against the disassembly. Then it runs a batch of one-trajectory releases.

    perf record -F 4000 -o /tmp/engine.data .venv/bin/python scripts/profile_engine.py smooth
    perf report -i /tmp/engine.data --no-children --sort symbol | grep -E '_ZN|NRT'
    # per instruction, e.g. for dopri5_step (address in /tmp/tmgym-profile/dopri5_step.addr):
    objdump -D -b binary -m i386:x86-64 --adjust-vma=$(cat /tmp/tmgym-profile/dopri5_step.addr) \\
        /tmp/tmgym-profile/dopri5_step.bin

Bodies: ``ellipsoid`` (nominal), ``smooth``, ``default`` and ``coarse`` precomputed fields on Castalia
(see scripts/bench_polyhedron.py). Prints the compiled time per trajectory (no Python overhead).
It reads private numba attributes (a compiled library's final module): a developer's tool, not API.
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="tmgym-profile-cache-")

import numpy as np  # noqa: E402

DUMP = Path(tempfile.gettempdir()) / "tmgym-profile"
DUMPED = ("dopri5_step", "_run_one", "_locate_impact", "polyhedron_surface_function")


def compiled_functions() -> list[tuple[int, str]]:
    """(address, mangled name) of every function numba has compiled in this process, sorted."""
    from numba.core.registry import CPUDispatcher

    entries, seen = set(), set()
    for obj in gc.get_objects():
        if not isinstance(obj, CPUDispatcher):
            continue
        for cres in obj.overloads.values():
            lib = cres.library
            if id(lib) in seen:
                continue
            seen.add(id(lib))
            try:
                functions = list(lib._final_module.functions)
            except Exception:  # noqa: BLE001 - a library loaded from a cache has no module
                continue
            for fn in functions:
                if fn.is_declaration:
                    continue
                address = lib.get_pointer_to_function(fn.name)
                if address:
                    entries.add((address, fn.name))
    return sorted(entries)


def write_perf_map(entries: list[tuple[int, str]]) -> Path:
    """Write perf's map of JIT symbols; a function's size is the gap to the next one."""
    path = Path(f"/tmp/perf-{os.getpid()}.map")
    DUMP.mkdir(exist_ok=True)
    with path.open("w") as f:
        for (address, name), (following, _) in zip(entries, entries[1:] + [(entries[-1][0] + 4096, "")]):
            f.write(f"{address:x} {min(following - address, 1 << 20):x} {name}\n")
            short = next((d for d in DUMPED if d in name), None)
            if short and not name.startswith(("cfunc", "_ZN7cpython")):
                (DUMP / f"{short}.bin").write_bytes(ctypes.string_at(address, following - address))
                (DUMP / f"{short}.addr").write_text(hex(address))
    return path


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("body", choices=["ellipsoid", "smooth", "default", "coarse"])
    ap.add_argument("--repeats", type=int, default=300, help="copies of each of the 24 releases")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_polyhedron import SMOOTH, _releases, coarse_field, load_castalia

    from tmgym.bodies import Ellipsoid
    from tmgym.sim import simulate_batch

    if args.body == "ellipsoid":
        body = Ellipsoid.nominal()
    else:
        castalia = load_castalia()
        spec = {"smooth": SMOOTH, "default": {}, "coarse": coarse_field(castalia.mean_radius)}[args.body]
        body = castalia.with_field("grid", **spec)
    _, _, p0, v0 = _releases(body, 24, 0.1, 100.0)
    simulate_batch(body, p0, v0, 0.1, n_threads=1)  # compile
    print("perf map:", write_perf_map(compiled_functions()), "; machine code of", DUMPED, "in", DUMP)
    positions, velocities = np.repeat(p0, args.repeats, axis=0), np.repeat(v0, args.repeats, axis=0)
    t = time.perf_counter()
    result = simulate_batch(body, positions, velocities, 0.1, n_threads=1)
    dt = time.perf_counter() - t
    print(f"{args.body}: {dt / len(positions) * 1e6:.0f} us per trajectory (compiled, one thread), "
          f"median steps {np.median(result.n_steps):.0f}")


if __name__ == "__main__":
    main()
