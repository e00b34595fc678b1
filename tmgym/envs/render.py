"""Pictures of an episode: the body, the release point, the trajectory and the bounces.

Drawn with matplotlib's object API on an Agg canvas (no pyplot state, no display needed). Left:
the body and the path in 3-D, seen from above the site. Right: the same path in the site's
local east/north plane, where the miss is read off.
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np

from ..bodies.base import Body
from .release import release_state

_GRIDS: "weakref.WeakKeyDictionary[Body, tuple[np.ndarray, ...]]" = weakref.WeakKeyDictionary()
_NON_INTERACTIVE = {"agg", "pdf", "ps", "svg", "pgf", "cairo", "template"}
_warned_no_window = False


def _surface_grid(body: Body, n_lat: int = 25, n_lon: int = 48) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if body not in _GRIDS:
        lat, lon = np.meshgrid(np.linspace(-89.0, 89.0, n_lat), np.linspace(-180.0, 180.0, n_lon), indexing="ij")
        pts, _ = body.surface_point(lat.ravel(), lon.ravel())
        pts = np.asarray(pts).reshape(n_lat, n_lon, 3)
        _GRIDS[body] = (pts[..., 0], pts[..., 1], pts[..., 2])
    return _GRIDS[body]


def _episode_geometry(core, episodes, last) -> dict[str, Any]:
    """Points (body frame, m) to draw for sub-env ``i`` of the last step (or the coming release)."""
    geo: dict[str, Any] = {"site": None, "release": None, "path": None, "bounces": None, "rest": None,
                           "title": "no episode yet"}
    if episodes is None:
        return geo
    s = episodes.sites
    geo["site"] = s.point[0]
    geo["frame"] = (s.east[0], s.north[0], s.normal[0])
    if last is None:
        params = core.scaling.to_release(np.zeros((1, len(core.scaling.free))))
        pos, _ = release_state(params, s.point[:1], s.normal[:1], s.east[:1], s.north[:1])
        geo["release"] = pos[0]
        geo["title"] = (f"site ({s.lat_deg[0]:.1f}, {s.lon_deg[0]:.1f}) deg, e = {episodes.restitution[0]:.2f}: "
                        "mid-range release shown")
        return geo
    _, outcome = last
    info = outcome.info
    geo["release"] = info["release_position_m"][0]
    if outcome.simulated[0]:
        r = outcome.result[0]
        if r.trajectory is not None:
            geo["path"] = r.trajectory[1][:, :3]
        geo["bounces"] = np.array([imp.point for imp in r.impacts]).reshape(-1, 3)
    if info["status"][0] == "settled":
        geo["rest"] = info["rest_point_m"][0]
        geo["title"] = (f"settled in {info['settling_time_s'][0]:.0f} s after {info['n_impacts'][0]} impacts, "
                        f"miss {info['miss_distance_m'][0]:.1f} m (e = {episodes.restitution[0]:.2f})")
    else:
        geo["title"] = f"{info['status'][0]} (e = {episodes.restitution[0]:.2f})"
    return geo


def render_episode(core, episodes=None, last=None, width_px: int = 960, height_px: int = 480) -> np.ndarray:
    """(H, W, 3) uint8 picture of the last episode of a single-env core (row 0 of the batch)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3-D projection)

    dpi = 100
    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    geo = _episode_geometry(core, episodes, last)

    ax = fig.add_subplot(1, 2, 1, projection="3d")
    x, y, z = _surface_grid(core.body)
    ax.plot_surface(x, y, z, color="0.75", alpha=0.35, linewidth=0.2, edgecolor="0.55", shade=True)
    _draw_3d(ax, geo)
    r = core.body.bounding_radius
    ax.set_xlim(-r, r), ax.set_ylim(-r, r), ax.set_zlim(-r, r)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)"), ax.set_zlabel("z (m)")
    if geo["site"] is not None:
        d = geo["site"] / np.linalg.norm(geo["site"])
        ax.view_init(elev=float(np.degrees(np.arcsin(np.clip(d[2], -1, 1)))) * 0.7 + 15.0,
                     azim=float(np.degrees(np.arctan2(d[1], d[0]))))
    ax.set_title("body frame", fontsize=9)

    ax2 = fig.add_subplot(1, 2, 2)
    _draw_local(ax2, geo)
    fig.suptitle(geo["title"], fontsize=10)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _draw_3d(ax, geo: dict[str, Any]) -> None:
    if geo["path"] is not None:
        p = geo["path"]
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color="tab:blue", lw=2.0)
    if geo["bounces"] is not None and len(geo["bounces"]):
        b = geo["bounces"]
        ax.scatter(b[:, 0], b[:, 1], b[:, 2], color="tab:orange", s=12)
    if geo["release"] is not None:
        q = geo["release"]
        ax.scatter([q[0]], [q[1]], [q[2]], color="tab:blue", marker="^", s=40)
    if geo["site"] is not None:
        s = geo["site"]
        ax.scatter([s[0]], [s[1]], [s[2]], color="tab:red", marker="*", s=80)
    if geo["rest"] is not None:
        q = geo["rest"]
        ax.scatter([q[0]], [q[1]], [q[2]], color="tab:green", marker="o", s=30)


def _draw_local(ax, geo: dict[str, Any]) -> None:
    ax.set_title("site's east/north plane", fontsize=9)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.3)
    if geo["site"] is None:
        ax.text(0.5, 0.5, "reset() to draw a site", transform=ax.transAxes, ha="center")
        return
    east, north, _ = geo["frame"]
    s = geo["site"]

    def local(p):
        p = np.atleast_2d(p) - s
        return p @ east, p @ north

    if geo["path"] is not None:
        ax.plot(*local(geo["path"]), color="tab:blue", lw=1.0, label="trajectory")
    if geo["bounces"] is not None and len(geo["bounces"]):
        be, bn = local(geo["bounces"])
        ax.scatter(be, bn, color="tab:orange", s=14, zorder=3, label="bounces")
        for k, (u, v) in enumerate(zip(be[:9], bn[:9])):
            ax.annotate(str(k + 1), (u, v), fontsize=6, xytext=(2, 2), textcoords="offset points")
    if geo["release"] is not None:
        ax.scatter(*local(geo["release"]), color="tab:blue", marker="^", s=40, zorder=3, label="release")
    ax.scatter([0.0], [0.0], color="tab:red", marker="*", s=120, zorder=4, label="target site")
    if geo["rest"] is not None:
        re_, rn = local(geo["rest"])
        ax.scatter(re_, rn, color="tab:green", s=40, zorder=4, label="rest")
        ax.add_patch(_circle(float(np.hypot(re_[0], rn[0]))))
    ax.legend(loc="upper right", fontsize=7)


def _circle(radius: float):
    from matplotlib.patches import Circle

    return Circle((0.0, 0.0), radius, fill=False, ls="--", lw=0.6, color="tab:green", label="rest distance, in plane")


def show(frame: np.ndarray, window):
    """Show ``frame`` in a matplotlib window if one can exist; returns the window handle (or None)."""
    global _warned_no_window
    import matplotlib.pyplot as plt

    if plt.get_backend().lower() in _NON_INTERACTIVE:
        if not _warned_no_window:
            import gymnasium as gym

            gym.logger.warn(f"render_mode='human' needs an interactive matplotlib backend (have "
                            f"{plt.get_backend()!r}, no display?); nothing is shown")
            _warned_no_window = True
        return None
    if window is None:
        fig, ax = plt.subplots(figsize=(frame.shape[1] / 100, frame.shape[0] / 100))
        ax.set_axis_off()
        window = (fig, ax.imshow(frame))
    else:
        window[1].set_data(frame)
    plt.pause(0.001)
    return window


def close_window(window) -> None:
    import matplotlib.pyplot as plt

    plt.close(window[0])
