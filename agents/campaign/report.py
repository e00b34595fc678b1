"""``tmgym-campaign report``: latitude/longitude and 3-D body maps, and the best and worst sites, as PNG + Markdown.

Writes into the spec's ``report_dir``:

* ``map_<quantity>.png`` — latitude/longitude maps (one panel per policy and restitution) of the
  expected settling time, the CEP90 miss, the escape probability and the policy gain over the
  analytic optimum. Each site colours the part of the map nearest to it (by direction from the
  centre of mass); lists of fewer than 50 sites are drawn as dots.
* ``body_<quantity>.png`` — the same at the reference restitution painted on the body's surface
  (the shape model's own facets for a polyhedron), seen from +x and from -x.
* ``sites.md`` / ``site_stats.csv`` — the best and worst sites with their features and reasons,
  the rank correlation of each feature with the cost, and every site's statistics.
* ``README.md`` — what the campaign was, how much of it ran, the code versions of the report and of
  its dataset, and the figures.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from tmgym.bodies.base import Body, direction_of  # noqa: E402
from tmgym.version_info import code_version, same_code, version_line  # noqa: E402

from . import storage  # noqa: E402
from .spec import CampaignSpec, load_spec  # noqa: E402
from .stats import FEATURES, feature_correlations, policy_gain, rank_sites, site_statistics  # noqa: E402
from .worker import build_body  # noqa: E402

#: quantity -> (column, title, scale to display units, unit, colour map, diverging)
QUANTITIES = {
    "settling_time": ("mean_settling_time", "expected settling time", 1 / 60, "min", "viridis", False),
    "cep90_miss": ("cep90_miss", "CEP90 miss distance", 1.0, "m", "magma", False),
    "escape_probability": ("escape_rate", "escape probability", 100.0, "%", "Reds", False),
    "gain_over_analytic": ("gain", "cost gain over the analytic optimum", 1.0, "cost units", "RdBu", True),
}
_DOT_THRESHOLD = 50


def reference_restitution(spec: CampaignSpec) -> float:
    """The restitution of the 3-D maps and the tables: the paper's 0.1 if the campaign has it, else the first."""
    for e in spec.restitution:
        if math.isclose(e, 0.1):
            return e
    return spec.restitution[0]


# --- maps --------------------------------------------------------------------------------------
class _Nearest:
    """Nearest campaign site (by direction from the centre of mass) of arbitrary points or lat/lon."""

    def __init__(self, sites: pd.DataFrame):
        self.ids = sites["site"].to_numpy()
        self.tree = cKDTree(direction_of(sites["lat"].to_numpy(), sites["lon"].to_numpy()))

    def of_directions(self, d: np.ndarray) -> np.ndarray:
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        return self.ids[self.tree.query(d)[1]]


def _values_by_site(table: pd.DataFrame, column: str, n_sites: int) -> np.ndarray:
    v = np.full(n_sites, np.nan)
    v[table["site"].to_numpy()] = table[column].to_numpy(dtype=float)
    return v


def _limits(values: np.ndarray, diverging: bool, quantity: str = "") -> tuple[float, float]:
    finite = values[np.isfinite(values)]
    if quantity == "escape_probability":  # a percentage: from 0, and at least to 1%
        return 0.0, max(1.0, float(np.max(finite)) if finite.size else 1.0)
    if finite.size == 0:
        return (-1.0, 1.0) if diverging else (0.0, 1.0)
    if diverging:
        m = float(np.percentile(np.abs(finite), 98)) or 1e-9
        return -m, m
    lo, hi = float(np.percentile(finite, 2)), float(np.percentile(finite, 98))
    return (lo, hi) if hi > lo else (lo - 0.5, hi + 0.5)


def _panels(table: pd.DataFrame, spec: CampaignSpec) -> list[tuple[str, float]]:
    pols = [p.name for p in spec.policies if p.name in set(table["policy"])]
    return [(p, e) for p in pols for e in spec.restitution
            if ((table["policy"] == p) & np.isclose(table["restitution"], e)).any()]


def latlon_map(table: pd.DataFrame, sites: pd.DataFrame, spec: CampaignSpec, quantity: str, path: Path) -> Path:
    """Lat/lon maps of ``quantity`` (a key of QUANTITIES): a row per policy, a column per restitution,
    one colour scale per column (restitution changes the scale more than anything else)."""
    column, title, scale, unit, cmap, diverging = QUANTITIES[quantity]
    panels = _panels(table, spec)
    es = [e for e in spec.restitution if any(np.isclose(e, x) for _, x in panels)]
    pols = list(dict.fromkeys(p for p, _ in panels))
    fig, axes = plt.subplots(len(pols), len(es), figsize=(5.4 * len(es), 2.7 * len(pols) + 0.9), squeeze=False,
                             constrained_layout=True)
    n_sites = len(sites)
    dots = n_sites < _DOT_THRESHOLD
    if not dots:
        lat_c = np.linspace(-90, 90, 181)
        lon_c = np.linspace(-180, 180, 361)
        lat_g, lon_g = np.meshgrid(0.5 * (lat_c[1:] + lat_c[:-1]), 0.5 * (lon_c[1:] + lon_c[:-1]), indexing="ij")
        owner = _Nearest(sites).of_directions(direction_of(lat_g.ravel(), lon_g.ravel())).reshape(lat_g.shape)
    cm = plt.get_cmap(cmap).with_extremes(bad="0.8")
    for j, e in enumerate(es):
        col_sel = table[np.isclose(table["restitution"], e)]
        vmin, vmax = _limits(col_sel[column].to_numpy(dtype=float) * scale, diverging, quantity)
        im = None
        for i, pol in enumerate(pols):
            ax = axes[i, j]
            sel = col_sel[col_sel["policy"] == pol]
            if sel.empty:
                ax.set_visible(False)
                continue
            v = _values_by_site(sel, column, n_sites) * scale
            if dots:
                im = ax.scatter(sites["lon"], sites["lat"], c=v[sites["site"]], cmap=cm, vmin=vmin, vmax=vmax, s=80,
                                edgecolors="k", linewidths=0.4, plotnonfinite=True)
            else:
                im = ax.pcolormesh(lon_c, lat_c, np.ma.masked_invalid(v[owner]), cmap=cm, vmin=vmin, vmax=vmax,
                                   shading="flat", rasterized=True)
                if n_sites <= 400:
                    ax.plot(sites["lon"], sites["lat"], ".", color="k", ms=1.2, alpha=0.5)
            ax.set_xlim(-180, 180)
            ax.set_ylim(-90, 90)
            ax.set_xticks(range(-180, 181, 60))
            ax.set_yticks(range(-90, 91, 30))
            ax.set_title(f"{pol}, e = {e:g}", fontsize=10)
            if i == len(pols) - 1:
                ax.set_xlabel("longitude (deg)")
            if j == 0:
                ax.set_ylabel("latitude (deg)")
        if im is not None:
            fig.colorbar(im, ax=axes[:, j], location="bottom", shrink=0.8, aspect=30,
                         label=f"{title} ({unit}), e = {e:g}")
    note = ""
    if quantity == "escape_probability" and not np.nanmax(table[column].to_numpy(dtype=float), initial=0.0) > 0:
        note = " - no release escaped"
    fig.suptitle(f"{spec.name}: {title}" + (" (positive: better than analytic)" if diverging else "") + note
                 + "  [grey: undefined]")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _surface_triangles(body: Body) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) m, faces (F, 3)) to paint: the mesh of a polyhedron, else a lat/lon-grid surface."""
    if hasattr(body, "vertices") and hasattr(body, "faces"):
        return np.asarray(body.vertices), np.asarray(body.faces)
    lat = np.linspace(-90, 90, 37)
    lon = np.linspace(-180, 180, 73)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    pts, _ = body.surface_point(la.ravel(), lo.ravel())
    n_lon = len(lon)
    faces = []
    for i in range(len(lat) - 1):
        for j in range(n_lon - 1):
            a, b, c, d = i * n_lon + j, i * n_lon + j + 1, (i + 1) * n_lon + j, (i + 1) * n_lon + j + 1
            faces += [(a, b, d), (a, d, c)]
    return np.asarray(pts), np.asarray(faces)


def body_map(table: pd.DataFrame, sites: pd.DataFrame, spec: CampaignSpec, body: Body, quantity: str,
             restitution: float, path: Path) -> Path:
    """``quantity`` at ``restitution`` painted on the body, one row per policy, seen from +x and -x."""
    column, title, scale, unit, cmap, diverging = QUANTITIES[quantity]
    sel_all = table[np.isclose(table["restitution"], restitution)]
    pols = [p.name for p in spec.policies if p.name in set(sel_all["policy"])]
    verts, faces = _surface_triangles(body)
    tri = verts[faces]
    centroids = tri.mean(axis=1)
    owner = _Nearest(sites).of_directions(centroids)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True) + 1e-300
    vmin, vmax = _limits(sel_all[column].to_numpy(dtype=float) * scale, diverging, quantity)
    norm = matplotlib.colors.Normalize(vmin, vmax)
    cm = plt.get_cmap(cmap)
    views = ((25.0, -35.0, "from +x"), (25.0, 145.0, "from -x"))
    fig = plt.figure(figsize=(9.0, 2.9 * len(pols) + 0.9), constrained_layout=True)
    ext = np.max(np.abs(verts), axis=0)
    for i, pol in enumerate(pols):
        sel = sel_all[sel_all["policy"] == pol]
        v = _values_by_site(sel, column, len(sites))[owner] * scale
        rgba = cm(norm(v))
        rgba[~np.isfinite(v)] = (0.8, 0.8, 0.8, 1.0)
        for j, (elev, azim, label) in enumerate(views):
            ax = fig.add_subplot(len(pols), 2, 2 * i + j + 1, projection="3d")
            e_r, a_r = math.radians(elev), math.radians(azim)
            eye = np.array([math.cos(e_r) * math.cos(a_r), math.cos(e_r) * math.sin(a_r), math.sin(e_r)])
            shade = 0.55 + 0.45 * np.clip(normals @ eye, 0.0, 1.0)
            col = rgba.copy()
            col[:, :3] *= shade[:, None]
            ax.add_collection3d(Poly3DCollection(tri, facecolors=col, edgecolors="none", linewidths=0))
            ax.set_xlim(-ext[0], ext[0])
            ax.set_ylim(-ext[1], ext[1])
            ax.set_zlim(-ext[2], ext[2])
            ax.set_box_aspect(tuple(ext), zoom=1.35)
            ax.view_init(elev=elev, azim=azim)
            ax.set_axis_off()
            ax.set_title(f"{pol}, e = {restitution:g}, {label}", fontsize=9)
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cm)
    fig.colorbar(sm, ax=fig.axes, shrink=0.6, label=f"{title} ({unit})"
                 + (", positive: better than analytic" if diverging else ""))
    fig.suptitle(f"{spec.name}: {title} on the body (x = long axis, z = spin axis)")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


# --- tables ------------------------------------------------------------------------------------
def _fmt(x: float, digits: int = 3) -> str:
    return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{digits}g}"


def _site_rows(df: pd.DataFrame) -> list[str]:
    rows = []
    for _, r in df.iterrows():
        rows.append(
            f"| {int(r['rank'])} | {int(r['site'])} | {r['lat']:.1f} | {r['lon']:.1f} | "
            f"{_fmt(r['mean_cost'])} ± {_fmt(r['sem_cost'], 2)} | {_fmt(r['mean_settling_time'] / 60)} | "
            f"{_fmt(r['cep90_miss'])} | {100 * r['escape_rate']:.0f} | {r['slope_deg']:.1f} | "
            f"{1e3 * r['normal_gravity_mps2']:.3f} | {r['long_end_angle_deg']:.0f} | {r['reasons']} |")
    return rows


_SITE_HEADER = ["| rank | site | lat (deg) | lon (deg) | mean cost ± sem | settling (min) | CEP90 (m) | escape (%) | "
                "slope (deg) | g_n (mm/s^2) | from long axis (deg) | reasons |",
                "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]


def ranking_policy(stats: pd.DataFrame, restitution: float) -> str:
    """The policy with the lowest mean cost over all sites at ``restitution`` (the one a mission would fly)."""
    sel = stats[np.isclose(stats["restitution"], restitution)]
    return str(sel.groupby("policy")["mean_cost"].mean().idxmin())


def sites_markdown(stats: pd.DataFrame, sites: pd.DataFrame, spec: CampaignSpec, restitution: float,
                   n: int = 10) -> str:
    pol = ranking_policy(stats, restitution)
    best, worst = rank_sites(stats, sites, pol, restitution, n=n)
    corr = feature_correlations(stats[np.isclose(stats["restitution"], restitution)], sites)
    lines = [f"# {spec.name}: best and worst sites", "",
             f"Ranked by the mean cost (the environment's reward, negated) of **{pol}** — the policy with the lowest "
             f"mean cost over all sites — at e = {restitution:g}; {int(stats['episodes'].median())} releases per site. "
             f"Settling time over the settled releases; CEP90: 90th percentile of the miss distance (– where more "
             f"than 10% did not settle); g_n: effective gravity along the inward normal. *Reasons* lists the site "
             f"features that lie in their worst (or best) 20% among all sites, of those features whose rank "
             f"correlation with the cost over all sites is at least 0.3 in size (table at the end).", "",
             f"## Best {len(best)} sites", "", *_SITE_HEADER, *_site_rows(best), "",
             f"## Worst {len(worst)} sites", "", *_SITE_HEADER, *_site_rows(worst), "",
             "## What goes with a high cost (Spearman rank correlation over all sites)", "",
             "| policy | " + " | ".join(FEATURES[f][0] for f in FEATURES) + " |",
             "|---|" + "---:|" * len(FEATURES)]
    for p in [p.name for p in spec.policies]:
        c = corr[corr["policy"] == p].set_index("feature")["spearman_rho"]
        if c.empty:
            continue
        lines.append(f"| {p} | " + " | ".join(_fmt(c.get(f, np.nan), 2) for f in FEATURES) + " |")
    lines.append("")
    lines.append("Positive: sites with more of the feature cost more. 'Angle from the long axis' is small at the "
                 "long ends, so a negative correlation means the long ends cost more.")
    return "\n".join(lines) + "\n"


def _summary_table(stats: pd.DataFrame, gains: pd.DataFrame | None) -> list[str]:
    lines = ["| policy | e | sites | mean cost | mean settling (min) | median CEP90 (m) | mean escape (%) | "
             "mean gain over analytic | sites better than analytic |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for (pol, e), g in stats.groupby(["policy", "restitution"], sort=False):
        gain, better = "–", "–"
        if gains is not None and pol in set(gains["policy"]):
            gg = gains[(gains["policy"] == pol) & np.isclose(gains["restitution"], e)]
            if not gg.empty:
                gain = f"{gg['gain'].mean():+.3f} ± {gg['gain'].std(ddof=1) / np.sqrt(len(gg)) if len(gg) > 1 else 0:.3f}"
                better = f"{int(((gg['gain'] - 2 * gg['sem_gain']) > 0).sum())} of {len(gg)} (by > 2 sem)"
        lines.append(f"| {pol} | {e:g} | {len(g)} | {g['mean_cost'].mean():.3f} | "
                     f"{g['mean_settling_time'].mean() / 60:.2f} | {_fmt(g['cep90_miss'].median())} | "
                     f"{100 * g['escape_rate'].mean():.2f} | {gain} | {better} |")
    return lines


def _shown(path: Path) -> str:
    """A path as shown in a report: relative to the working directory (where output paths start) when inside it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)



def _provenance_note(made: dict, now: dict) -> str:
    """What the campaign README says when the dataset's commit is not the report's: a warning where the code
    differs (or cannot be compared), a plain statement where only reports/ changed in between."""
    a, b = made.get("git_commit"), now.get("git_commit")
    if a == b:
        return ""
    if same_code(a, b):
        return " The dataset's commit differs from the report's only under reports/: the same code."
    return (" **The dataset was computed from another commit**: rerun with a fresh output_dir to recompute it with "
            "this code.")

def write_report(spec: "CampaignSpec | str | Path", n_table: int = 10) -> Path:
    """Read the dataset of ``spec`` and write the report (see the module docstring); returns the folder."""
    spec = load_spec(spec)
    root = spec.output_path
    if not (root / storage.MANIFEST).exists():
        raise FileNotFoundError(f"no campaign dataset at {root}: run `tmgym-campaign run` first")
    out = spec.report_path
    out.mkdir(parents=True, exist_ok=True)
    df = storage.read_dataset(root)
    sites = storage.read_sites(root)
    stats = site_statistics(df)
    order = {p.name: i for i, p in enumerate(spec.policies)}
    stats = stats.sort_values(["policy", "restitution", "site"], key=lambda s: s.map(order) if s.name == "policy"
                              else s).reset_index(drop=True)
    has_analytic = "analytic" in set(stats["policy"]) and len(set(stats["policy"])) > 1
    gains = policy_gain(df) if has_analytic else None
    table = stats if gains is None else stats.merge(gains[["policy", "site", "restitution", "gain", "sem_gain",
                                                           "relative_gain"]], on=["policy", "site", "restitution"],
                                                    how="left")
    table.merge(sites, on="site", suffixes=("", "_site")).to_csv(out / "site_stats.csv", index=False,
                                                                   float_format="%.6g")
    e_ref = reference_restitution(spec)
    figures = []
    body = build_body(spec, field="direct")  # geometry only
    for q in QUANTITIES:
        t = table if q != "gain_over_analytic" else (None if gains is None else table[table["policy"] != "analytic"])
        if t is None:
            continue
        figures.append(latlon_map(t, sites, spec, q, out / f"map_{q}.png"))
        figures.append(body_map(t, sites, spec, body, q, e_ref, out / f"body_{q}.png"))
    (out / "sites.md").write_text(sites_markdown(stats, sites, spec, e_ref, n=n_table))
    manifest = storage.read_manifest(root) or {}
    now, made = code_version(), manifest.get("code_version", {})
    n_files = len(storage.chunk_files(root))
    failures = storage.read_failures(root)
    lines = [f"# Campaign {spec.name}", "", spec.description.strip(), "",
             f"- body: {json.dumps(manifest.get('body', {}))}",
             f"- sites: {spec.n_sites} ({spec.sites.kind}); policies: {', '.join(p.name for p in spec.policies)}; "
             f"restitution: {', '.join(f'{e:g}' for e in spec.restitution)}; {spec.releases_per_site} releases per "
             f"site, policy and e (seed {spec.seed})",
             f"- dataset: `{_shown(root)}` — {n_files} of {spec.n_chunks} chunks, {len(df):,} of {spec.n_trajectories:,} "
             f"trajectories" + (f"; {len(failures)} chunks failed in the last run" if failures else ""),
             f"- report made from: {version_line(now)}",
             f"- dataset computed by: {version_line(made)} Spec hash {spec.result_hash[:12]}."
             + _provenance_note(made, now),
             "", "## Per policy (means over sites)", "", *_summary_table(stats, gains), "",
             "Gain: the analytic optimum's mean cost minus the policy's, paired release by release (common random "
             "numbers); positive is better than analytic.", "",
             "## Best and worst sites", "", f"See [sites.md](sites.md) (e = {e_ref:g}); every site in "
             f"[site_stats.csv](site_stats.csv).", "", "## Maps", ""]
    lines += [f"![{p.stem}]({p.name})" for p in figures]
    (out / "README.md").write_text("\n".join(lines) + "\n")
    return out
