"""Fig. 5: two Monte Carlo runs on the real Castalia shape model, at a smooth site and at a ridge nearby.

The paper shows that a ridge through the impact site disperses the rebounding markers more than a smoother site
in the same area (e = 0.1); it does not give its sites. We scale the Hudson & Ostro radar model to the paper's
asteroid (mean radius 265 m, 3 g/cm^3, 19 h), pick among random candidate sites in one region the smoothest and
the roughest convex one (roughness: the spread of the surface normals within 30 m), and compare the median travel
and the spread of the displacements from first impact to rest. Gravity is the exact polyhedron sum, or the cached
near-body field grid when it has been built.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from reproduction.common import CASTALIA, HOUR, Report, run_site, unwrap
from reproduction.verdicts import Claim, Tally
from tmgym.bodies import Body, Polyhedron, fibonacci_sites, site_properties
from tmgym.bodies.field_grid import FieldGridSpec, cache_dir, cache_key

RIDGE = Claim(
    "Fig. 5: a ridge through the impact site disperses the rebounding markers more than a smoother site nearby",
    "ridge site more dispersed",
    "ridge/smooth ratio of the median travel and of the displacement spread (two cases)",
    Tally(1.2, "", "'more widely dispersed' read as at least 20 % more", above=True, partly="any"))


def fig5(rep: Report) -> None:
    """Fig. 5 on Castalia, or a 'not checked' finding when the shape model is not beside the checkout."""
    if not CASTALIA.exists():
        msg = f"Fig. 5 skipped: shape model {CASTALIA} not found."
        print(msg)
        rep.sections.append(f"## Fig. 5 — Castalia\n\n**Not reproduced.** {msg}\n")
        rep.skip(RIDGE, msg)
        rep.numbers["fig5"] = {"skipped": msg}
        return
    _fig5_castalia(rep)


def _fig5_castalia(rep: Report) -> None:
    """Pick the two sites, run them, draw Fig. 5 and judge the ridge claim."""
    s = rep.sizes
    body = Polyhedron.from_file(str(CASTALIA), unit="km", density=3000.0, rotation_period=19 * HOUR,
                                mean_radius=265.0)
    body, field_note = _castalia_field(body, rep.castalia_field)
    e = 0.1
    # Candidate sites in one region of the surface; per site, the spread of the surface normals within
    # 30 m (roughness) and the sign of the local curvature (convexity > 0 on a crest).
    lat0, lon0 = 0.0, 90.0
    rng = np.random.default_rng(55)
    cand_lat = lat0 + rng.uniform(-30, 30, s.castalia_candidates)
    cand_lon = lon0 + rng.uniform(-30, 30, s.castalia_candidates)
    sp = site_properties(body, cand_lat, cand_lon)
    rough, convex = _roughness(body, sp.point, sp.normal, s.roughness_probes)
    usable = sp.slope_deg < 20.0
    smooth_i = int(np.flatnonzero(usable)[np.argmin(rough[usable])])
    crest = usable & (convex > 0)
    ridge_i = int(np.flatnonzero(crest)[np.argmax(rough[crest])]) if crest.any() else int(np.argmax(rough))
    picks = {"smooth": smooth_i, "ridge": ridge_i}
    sites = {k: (float(cand_lat[i]), float(cand_lon[i])) for k, i in picks.items()}
    runs = {k: run_site(body, sites[k], e, s.castalia_runs, 90 + j) for j, k in enumerate(picks)}
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for a, (k, r) in zip(ax, runs.items()):
        smooth = k == "smooth"
        i = picks[k]
        c = sites[k][1]
        a.plot(unwrap(r.rest_lon, c), r.rest_lat, "+" if smooth else "*",
               color="tab:green" if smooth else "tab:purple", ms=5, alpha=0.6, label="rest points")
        a.plot(unwrap(r.first_lon, c), r.first_lat, "s" if smooth else "x", color="k", ms=4, mfc="none",
               label="first impacts")
        a.set(xlabel="longitude (deg)", ylabel="latitude (deg)",
              title=f"{k} site ({sites[k][0]:.1f}, {sites[k][1]:.1f}): normals vary {rough[i]:.1f}° within 30 m, "
                    f"slope {sp.slope_deg[i]:.0f}°")
        a.title.set_fontsize(9)
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle(f"Fig. 5: Castalia scaled to R0 = 265 m (3 g/cm³, 19 h), e = {e}")
    name = rep.save(fig, "fig05_castalia.png")
    sm, ri = runs["smooth"], runs["ridge"]
    ratio = float(np.median(ri.travel) / np.median(sm.travel))
    spread_ratio = ri.spread / sm.spread
    rep.numbers["fig5"] = {"sites": sites, "roughness_deg": [float(rough[smooth_i]), float(rough[ridge_i])],
                           "convexity": [float(convex[smooth_i]), float(convex[ridge_i])],
                           "slope_deg": [float(sp.slope_deg[smooth_i]), float(sp.slope_deg[ridge_i])],
                           "smooth_travel_m": float(np.median(sm.travel)),
                           "ridge_travel_m": float(np.median(ri.travel)),
                           "smooth_spread_m": sm.spread, "ridge_spread_m": ri.spread,
                           "settled": [sm.n_settled, ri.n_settled], "runs": s.castalia_runs}
    rep.sections.append(
        f"## Fig. 5 — two sites on the scaled Castalia model\n\n![Fig. 5]({name})\n\n"
        f"Castalia (Hudson & Ostro 1994 radar model, 4092 faces) scaled to a mean radius of 265 m, 3 g/cm³, 19 h, "
        f"{field_note}. Among {s.castalia_candidates} candidate sites within ±30° of (lat, lon) = "
        f"({lat0:g}, {lon0:g}) with slopes under 20°, the smoothest (least variation of the surface normal within "
        f"30 m) and the roughest convex one (a crest) were taken. {s.castalia_runs} releases each, e = {e}. "
        f"Median travel from first impact: smooth {np.median(sm.travel):.1f} m, ridge {np.median(ri.travel):.1f} m; "
        f"spread of the displacements: {sm.spread:.1f} m vs {ri.spread:.1f} m; settled "
        f"{sm.n_settled}/{s.castalia_runs} and {ri.n_settled}/{s.castalia_runs}.\n")
    rep.judge(RIDGE, [ratio, spread_ratio], f"ridge/smooth: median travel {ratio:.2f}, displacement spread "
              f"{spread_ratio:.2f}", "our sites are picked by a roughness measure; the paper's exact sites are not given")


def _castalia_field(body, choice: str):
    """The gravity evaluation for Fig. 5: the cached near-body grid if built ("auto"), else the direct sum.

    Building the grid for Castalia takes about two minutes on this machine, a large part of the whole report;
    once cached (``--castalia-field grid`` builds it) it is ~200x faster and agrees to 1e-4 in |g|.
    """
    if choice == "direct":
        return body, "exact polyhedron gravity (direct Werner-Scheeres sum)"
    spec = FieldGridSpec().resolved(body)
    cached = (cache_dir() / f"{cache_key(body.mesh_hash, spec)}.npz").is_file()
    if choice == "grid" or cached:
        return body.with_field("grid"), "polyhedron gravity from the cached near-body grid (tmgym.bodies.field_grid)"
    print("Fig. 5: no cached Castalia field grid; using the direct polyhedron sum (slower; "
          "--castalia-field grid builds the cache once)")
    return body, "exact polyhedron gravity (direct Werner-Scheeres sum)"


def _roughness(body: Body, points: np.ndarray, normals: np.ndarray, n_probes: int, radius: float = 30.0):
    """Per site: RMS angle (deg) between its normal and the surface normals within ``radius`` m, and the
    mean (n_j - n_i).(p_j - p_i)/|p_j - p_i|^2 over those neighbours (1/m; > 0 convex, < 0 concave)."""
    probe_lat, probe_lon = fibonacci_sites(body, n_probes)
    probe_p, probe_n = body.surface_point(probe_lat, probe_lon)
    rough = np.zeros(points.shape[0])
    convex = np.zeros(points.shape[0])
    for i, (p, n) in enumerate(zip(points, normals)):
        d = probe_p - p
        dist2 = np.einsum("ij,ij->i", d, d)
        near = (dist2 < radius**2) & (dist2 > 1e-6)
        if not near.any():
            continue
        cosang = np.clip(probe_n[near] @ n, -1, 1)
        rough[i] = float(np.degrees(np.sqrt(np.mean(np.arccos(cosang) ** 2))))
        convex[i] = float(np.mean(np.einsum("ij,ij->i", probe_n[near] - n, d[near]) / dist2[near]))
    return rough, convex

