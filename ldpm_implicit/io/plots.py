"""Figures (matplotlib, Agg backend, imported only here)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..geometry.placement import Mesostructure
from ..geometry.superellipse import boundary
from .files import write_with


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_mesostructure(ax, meso: Mesostructure, title: str = "") -> None:
    from matplotlib.collections import PolyCollection

    pts = boundary(meso.x, meso.y, meso.a, meso.b, meso.m, meso.angle, 96)
    ax.add_collection(PolyCollection(pts, facecolors="0.35", edgecolors="0.1", linewidths=0.3))
    ax.add_patch(_outline(meso))
    ax.set_xlim(-0.02 * meso.width, 1.02 * meso.width)
    ax.set_ylim(-0.02 * meso.height, 1.02 * meso.height)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_frame_on(False)
    if title:
        ax.set_title(title, fontsize=9)


def _outline(meso: Mesostructure):
    """The specimen's outline: its rectangle, or its disk's circle."""
    from matplotlib.patches import Circle, Rectangle

    if meso.shape == "disk":
        return Circle((0.5 * meso.width, 0.5 * meso.height), 0.5 * meso.width, fill=False,
                      edgecolor="k", linewidth=0.8)
    return Rectangle((0, 0), meso.width, meso.height, fill=False, edgecolor="k",
                     linewidth=0.8)


def save_mesostructure(path: str | Path, meso: Mesostructure, title: str = "") -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(3.2, 3.2 * meso.height / meso.width * 0.9 + 0.4))
    draw_mesostructure(ax, meso, title or f"{meso.n} particles, {100 * meso.fraction:.1f} %")
    fig.tight_layout()
    write_with(path, lambda t: fig.savefig(t, dpi=200))
    plt.close(fig)


def save_mesostructure_grid(path: str | Path, mesos: Sequence[Mesostructure],
                            titles: Sequence[str]) -> None:
    """Several specimens side by side (the look of the paper's Fig. 7)."""
    plt = _pyplot()
    n = len(mesos)
    aspect = mesos[0].height / mesos[0].width
    fig, axes = plt.subplots(1, n, figsize=(2.0 * n, 2.0 * aspect + 0.5), squeeze=False)
    for ax, meso, title in zip(axes[0], mesos, titles):
        draw_mesostructure(ax, meso, title)
    fig.tight_layout()
    write_with(path, lambda t: fig.savefig(t, dpi=200))
    plt.close(fig)


def is_png(path: str | Path) -> bool:
    with open(path, "rb") as fh:
        return fh.read(8) == b"\x89PNG\r\n\x1a\n"


__all__ = ["draw_mesostructure", "is_png", "save_mesostructure", "save_mesostructure_grid"]


def draw_lattice(ax, meso: Mesostructure, lattice, title: str = "",
                 window: tuple[float, float, float, float] | None = None) -> None:
    """Particles (grey), cell boundaries (black), computational points (red): Figs. 4b, 5."""
    from matplotlib.collections import LineCollection

    draw_mesostructure(ax, meso, title)
    pieces = lattice.info["pieces"]
    ax.add_collection(LineCollection(pieces, colors="k", linewidths=0.4))
    ms = 1.0 if window is None else 3.0
    ax.plot(lattice.point_xy[:, 0], lattice.point_xy[:, 1], ".", color="tab:red", ms=ms,
            mew=0)
    if window is not None:
        x0, y0, x1, y1 = window
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)


def save_tessellation(path: str | Path, meso: Mesostructure, lattices, titles) -> None:
    """Each lattice in full and in a 40 x 40 mm window at the specimen's lower left corner."""
    plt = _pyplot()
    n = len(lattices)
    aspect = meso.height / meso.width
    fig, axes = plt.subplots(2, n, figsize=(4.2 * n, 4.2 * aspect + 4.6), squeeze=False,
                             gridspec_kw={"height_ratios": [aspect, 1.0]})
    side = min(40.0, meso.width, meso.height)
    for k, (lat, title) in enumerate(zip(lattices, titles)):
        draw_lattice(axes[0, k], meso, lat, title)
        draw_lattice(axes[1, k], meso, lat, f"{title}: lower-left {side:.0f} mm",
                     window=(-1, -1, side, side))
    fig.tight_layout()
    write_with(path, lambda t: fig.savefig(t, dpi=220))
    plt.close(fig)


def save_cracks(path: str | Path, panels, vmax: float | None = None) -> None:
    """Facets coloured by crack opening (mm), one panel per (mesostructure, segments, opening
    per point, title): the look of the paper's Fig. 9. Openings below 1 % of the largest are
    not drawn."""
    from matplotlib.collections import LineCollection, PolyCollection

    plt = _pyplot()
    n = len(panels)
    meso0 = panels[0][0]
    aspect = meso0.height / meso0.width
    fig, axes = plt.subplots(1, n, figsize=(3.0 * n + 1.0, 3.0 * aspect * 0.95 + 0.6),
                             squeeze=False)
    vmax = vmax or max(float(np.max(w)) for _, _, w, _ in panels) or 1.0
    lc = None
    for ax, (meso, segs, w, title) in zip(axes[0], panels):
        pts = boundary(meso.x, meso.y, meso.a, meso.b, meso.m, meso.angle, 48)
        ax.add_collection(PolyCollection(pts, facecolors="0.85", edgecolors="none"))
        show = w > 0.01 * vmax
        lc = LineCollection(segs[show], array=w[show], cmap="inferno_r", linewidths=1.2)
        lc.set_clim(0, vmax)
        ax.add_collection(lc)
        ax.add_patch(_outline(meso))
        ax.set_xlim(0, meso.width)
        ax.set_ylim(0, meso.height)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title, fontsize=9)
    fig.colorbar(lc, ax=axes[0].tolist(), shrink=0.7, label="crack opening (mm)")
    write_with(path, lambda t: fig.savefig(t, dpi=180))
    plt.close(fig)


def save_zone(path: str | Path, zone, lattice, meso: Mesostructure, specimen,
              title: str = "", growth: tuple = ()) -> None:
    """Where the specimen is particles (``[model] adaptive``): the pre-solve's stress measure
    over its maximum with the zone it marked and the strip of particles, and the coupled
    model (the continuum's triangles, the zone's aggregates), in the specimen's
    coordinates; ``growth``: the zone's growths in the run (zone_growth.ZoneGrowth.events),
    each strip drawn with the step it was taken at (the lattice is the last one's)."""
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Rectangle

    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 7.5))
    pre = zone.presolve
    ax = axes[0]
    if pre is not None:
        p = pre.mesh.points
        im = ax.tripcolor(p[:, 0], p[:, 1], pre.mesh.triangles, np.clip(pre.ratio, 0, 1),
                          cmap="viridis", vmin=0, vmax=1)
        fig.colorbar(im, ax=ax, fraction=0.03, label="stress measure / its max")
        c = p[pre.mesh.triangles[pre.zone]].mean(axis=1)
        ax.plot(c[:, 0], c[:, 1], ".", color="r", ms=2, label="zone (>= threshold)")
        ax.legend(fontsize=7, loc="upper left")
    for a in axes:
        a.add_patch(Rectangle((zone.x0, 0), zone.width, specimen.height, fill=False,
                              ec="r", lw=1.0))
        a.set_xlim(-0.01 * specimen.width, 1.01 * specimen.width)
        a.set_aspect("equal")
    ax.set_title(f"{title}: the elastic pre-solve, particles in x = {zone.x0:.1f} to "
                 f"{zone.x1:.1f} mm", fontsize=9)
    ax = axes[1]
    region = lattice.continuum
    for k, g in enumerate(growth):
        ax.add_patch(Rectangle((g["x0_mm"], 0), g["x1_mm"] - g["x0_mm"], specimen.height,
                               fill=False, ec="C1", lw=0.8, ls="--"))
        ax.text(g["x1_mm"], specimen.height * (0.95 - 0.07 * (k % 10)),
                f" step {g['step']}", fontsize=6, color="C1", va="top")
    offset = region.offset if region is not None else 0.0
    for side in (region.sides if region is not None else ()):
        pts = side.mesh.points + [region.offset, 0.0]
        ax.triplot(pts[:, 0], pts[:, 1], side.mesh.triangles, color="0.6", lw=0.3)
    grains = boundary(meso.x + offset, meso.y, meso.a, meso.b, meso.m, meso.angle, 48)
    ax.add_collection(PolyCollection(grains, facecolors="0.35", edgecolors="0.1",
                                     linewidths=0.3))
    grew = (f"; the zone grew {len(growth)} time{'s' if len(growth) > 1 else ''} (dashed)"
            if growth else "")
    ax.set_title(f"{lattice.n_cells} cells, {region.n_nodes if region else 0} continuum "
                 f"nodes, {region.n_elements if region else 0} triangles{grew}", fontsize=9)
    fig.tight_layout()
    write_with(path, lambda t: fig.savefig(t, dpi=150, format="png"))
    plt.close(fig)
