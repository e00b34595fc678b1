"""Fingerprint the engine's results on several bodies, to prove a refactor keeps the bits (issue #19).

``dump OUT BODY...`` runs fixed releases (96 per body, 24 with the direct sum; e = 0.3 without and with friction 0.2,
one thread) and field queries (gravity, potential, surface function at 500 points), prints the time per step and
writes every result's bytes to OUT (pickle). ``compare A B`` says, per body and output, whether two dumps are
byte-equal. Run ``dump`` once before a change and once after (each with its own ``TMGYM_NUMBA_CACHE``)::

    TMGYM_NUMBA_CACHE=/tmp/a python scripts/engine_fingerprint.py dump /tmp/before.pkl ellipsoid embedded-grid
    python scripts/engine_fingerprint.py compare /tmp/before.pkl /tmp/after.pkl

Bodies: ellipsoid (nominal), embedded-grid (shipped field), embedded-direct, castalia-grid (needs the shape model).
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time

import numpy as np


def _bodies():
    from tmgym.bodies import Ellipsoid, Polyhedron, embedded_irregular
    from tmgym.paths import shapes_dir

    return {"ellipsoid": lambda: Ellipsoid.nominal(),
            "embedded-grid": lambda: embedded_irregular(field="grid"),
            "embedded-direct": lambda: embedded_irregular(),
            "castalia-grid": lambda: Polyhedron.from_file(shapes_dir() / "castalia.obj", unit="km", density=2100.0,
                                                          rotation_period=4.07 * 3600.0, field="grid")}


def _recorded_impacts(r, n: int) -> bytes:
    """The recorded rows of the impact table only (the rest of the buffer is uninitialised)."""
    k = r.impacts.shape[1]
    return np.concatenate([r.impacts[i, :min(int(r.n_impacts[i]), k)].ravel() for i in range(n)]).tobytes()


def dump(out: str, names: list[str]) -> None:
    from tmgym.sim import simulate_batch

    bodies = _bodies()
    data = {}
    for name in names:
        body = bodies[name]()
        rng = np.random.default_rng(1)
        n = 24 if "direct" in name else 96
        lat = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0, n)))
        lon = rng.uniform(-180.0, 180.0, n)
        points, normals = zip(*(body.surface_point(a, b) for a, b in zip(lat, lon)))
        pos = np.array(points) + 100.0 * np.array(normals)
        vel = -0.1 * np.array(normals) + rng.normal(0.0, 0.02, (n, 3))
        simulate_batch(body, pos[:2], vel[:2], 0.3, n_threads=1)  # load the compiled engine before timing
        t = time.perf_counter()
        free = simulate_batch(body, pos, vel, 0.3, n_threads=1)
        t_free = time.perf_counter() - t
        t = time.perf_counter()
        rough = simulate_batch(body, pos, vel, 0.3, friction=0.2, n_threads=1)
        t_rough = time.perf_counter() - t
        q = rng.normal(size=(500, 3))
        q *= body.bounding_radius * rng.uniform(0.9, 2.0, (500, 1)) / np.linalg.norm(q, axis=1, keepdims=True)
        fields = ("status", "settling_time", "final_position", "n_steps")
        data[name] = {
            "acceleration": body.acceleration(q).tobytes(), "potential": np.asarray(body.potential(q)).tobytes(),
            "surface_function": np.array([body.surface_function(x) for x in q]).tobytes(),
            "no friction": [np.asarray(getattr(free, f)).tobytes() for f in fields] + [_recorded_impacts(free, n)],
            "friction": [np.asarray(getattr(rough, f)).tobytes() for f in fields + ("sliding_distance",)],
        }
        steps = int(np.sum(free.n_steps))
        print(f"{name}: {n} releases, {t_free:.3f} s ({t_free / steps * 1e6:.2f} us/step over {steps} steps); "
              f"with friction {t_rough:.3f} s", flush=True)
    with open(out, "wb") as fh:
        pickle.dump(data, fh)


def compare(a: str, b: str) -> int:
    with open(a, "rb") as fa, open(b, "rb") as fb:
        x, y = pickle.load(fa), pickle.load(fb)
    differ = 0
    for body in sorted(set(x) & set(y)):
        for key in x[body]:
            same = x[body][key] == y[body][key]
            differ += not same
            print(f"{body:16s} {key:17s} {'byte-equal' if same else 'DIFFERENT'}")
    return 1 if differ else 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump")
    d.add_argument("out")
    d.add_argument("bodies", nargs="+", choices=sorted(_bodies()))
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    args = p.parse_args(argv)
    if args.cmd == "dump":
        dump(args.out, args.bodies)
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
