"""Random take-and-place of the particles: paper section 3-2.

Largest first; each try draws an angle, then a centre uniformly among the positions where the
enlarged particle lies inside the specimen (exact bounding box from the support function, so
no try is wasted on the outline). Overlap: the paper's test, boundary points of each enlarged
particle checked with eq (12) against the other, both ways. Broad phase: a uniform cell grid
of bounding circles (cell = the largest enlarged diameter), so a try is tested only against
the particles in the 3 x 3 cells around it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import CaseError
from .grading import ParticleSet
from .inputs import Aggregates, Specimen
from .superellipse import area, half_extents, inside, local_boundary, to_global


@dataclass(frozen=True)
class Mesostructure:
    """Placed particles; arrays of length N, mm and radians (major-axis angle from +x).

    ``a_enl``/``b_enl`` are the enlarged semi-axes used for placement (mortar layer).
    """

    width: float
    height: float
    x: np.ndarray
    y: np.ndarray
    a: np.ndarray
    b: np.ndarray
    m: np.ndarray
    angle: np.ndarray
    interval: np.ndarray
    a_enl: np.ndarray
    b_enl: np.ndarray
    sieves: np.ndarray = field(default_factory=lambda: np.zeros(0))
    target_area: np.ndarray = field(default_factory=lambda: np.zeros(0))
    shape: str = "rectangle"      # or "disk": of diameter width, centred at (W/2, H/2)

    def __post_init__(self):
        for name in ("x", "y", "a", "b", "m", "angle", "a_enl", "b_enl"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))
        object.__setattr__(self, "interval", np.asarray(self.interval, dtype=int))

    @property
    def n(self) -> int:
        return len(self.x)

    @property
    def areas(self) -> np.ndarray:
        return area(self.a, self.b, self.m)

    @property
    def specimen_area(self) -> float:
        """mm^2: the section's (a rectangle's or a disk's)."""
        if self.shape == "disk":
            return float(np.pi * self.width**2 / 4.0)
        return self.width * self.height

    @property
    def fraction(self) -> float:
        return float(self.areas.sum() / self.specimen_area)

    def interval_area(self) -> np.ndarray:
        return np.bincount(self.interval, weights=self.areas, minlength=len(self.target_area))


class _Grid:
    """Uniform cell grid of placed particles' centres (fixed-capacity rows, -1 padded)."""

    def __init__(self, width: float, height: float, cell: float):
        self.cell = cell
        self.nx, self.ny = max(1, int(np.ceil(width / cell))), max(1, int(np.ceil(height / cell)))
        self.members = np.full((self.nx * self.ny, 8), -1, dtype=np.int64)
        self.count = np.zeros(self.nx * self.ny, dtype=np.int64)

    def _ij(self, x, y):
        i = np.clip((np.asarray(x) / self.cell).astype(np.int64), 0, self.nx - 1)
        j = np.clip((np.asarray(y) / self.cell).astype(np.int64), 0, self.ny - 1)
        return i, j

    def add(self, k: int, x: float, y: float) -> None:
        i, j = self._ij(x, y)
        c = int(j * self.nx + i)
        if self.count[c] == self.members.shape[1]:
            grown = np.full((self.members.shape[0], 2 * self.members.shape[1]), -1, np.int64)
            grown[:, :self.members.shape[1]] = self.members
            self.members = grown
        self.members[c, self.count[c]] = k
        self.count[c] += 1

    def near(self, x, y) -> np.ndarray:
        """Indices of particles in the 3 x 3 cells around each point: (len(x), 9 C), -1 padded."""
        i, j = self._ij(x, y)
        out = []
        for dj in (-1, 0, 1):
            for di in (-1, 0, 1):
                ii, jj = i + di, j + dj
                valid = (ii >= 0) & (ii < self.nx) & (jj >= 0) & (jj < self.ny)
                cell = np.where(valid, jj * self.nx + ii, 0)
                out.append(np.where(valid[:, None], self.members[cell], -1))
        return np.concatenate(out, axis=1)


def place_particles(particles: ParticleSet, agg: Aggregates, specimen: Specimen,
                    rng: np.random.Generator, progress: bool = False) -> Mesostructure:
    """Place every particle or raise CaseError saying how far it got."""
    order = np.argsort(-(particles.a * particles.b), kind="stable")
    a, b, m = particles.a[order], particles.b[order], particles.m[order]
    interval = particles.interval[order]
    a_e, b_e = agg.enlargement.apply(a), agg.enlargement.apply(b)
    n, npts = len(a), agg.boundary_points
    W, H = specimen.width, specimen.height
    x, y, ang = np.zeros(n), np.zeros(n), np.zeros(n)
    pts = np.zeros((n, npts, 2))   # enlarged boundary samples, global coordinates
    local = local_boundary(a_e, b_e, m, npts) if n else np.zeros((0, npts, 2))
    # Bounding radius: b only for m <= 2; corners of m > 2 reach further (sqrt(2) b for a
    # square). The sampled maximum, plus 1 % for the arcs between samples.
    r_out = 1.01 * np.hypot(local[..., 0], local[..., 1]).max(axis=1) if n else np.zeros(0)
    grid = _Grid(W, H, 2.0 * float(r_out.max()) if n else 1.0)

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n, desc="placing", unit="particle", leave=False, disable=None)
    try:
        for k in range(n):
            if not _place_one(k, a_e, b_e, r_out, m, local, x, y, ang, pts, grid, W, H, rng,
                              agg.max_tries, specimen.shape == "disk"):
                placed = area(a[:k], b[:k], m[:k]).sum() / specimen.area
                lo, hi = particles.sieves[interval[k]], particles.sieves[interval[k] + 1]
                raise CaseError(
                    f"placement: particle {k + 1} of {n} (minor diameter {2 * a[k]:.2f} mm, "
                    f"interval {lo:.2f}-{hi:.2f} mm) found no free position in "
                    f"{agg.max_tries} tries; fraction reached {placed:.4f} of target "
                    f"{agg.fraction:.4f}; lower [aggregates] fraction or enlargement")
            grid.add(k, x[k], y[k])
            if bar is not None:
                bar.update()
    finally:
        if bar is not None:
            bar.close()
    return Mesostructure(W, H, x, y, a, b, m, ang, interval, a_e, b_e,
                         particles.sieves, particles.target_area, specimen.shape)


def _place_one(k, a_e, b_e, r_out, m, local, x, y, ang, pts, grid, W, H, rng, max_tries,
               disk: bool = False) -> bool:
    """Try batches of random poses; the first free one (in draw order) is taken (``disk``:
    only poses whose bounding circle lies in the disk of diameter W).

    Batches start small (most particles fit within a few tries) and double after a failed
    batch, so the vectorised tests stay cheap early and amortise Python overhead late.
    """
    # Inscribed radius: a for m >= 2; >= a/sqrt(2) down to the rhombus m = 1.
    inner = np.where(m >= 2.0, 1.0, np.sqrt(0.5)) * a_e
    tries, nb = 0, 8
    while tries < max_tries:
        nb = min(nb, max_tries - tries)
        tries += nb
        angles = rng.uniform(0.0, np.pi, nb)
        hx, hy = half_extents(a_e[k], b_e[k], m[k], angles)
        cx = hx + rng.random(nb) * np.maximum(W - 2 * hx, 0.0)
        cy = hy + rng.random(nb) * np.maximum(H - 2 * hy, 0.0)
        free = (2 * hx < W) & (2 * hy < H)
        if disk:     # inside the disk by its bounding circle (a wall keeps it whole)
            free &= np.hypot(cx - 0.5 * W, cy - 0.5 * H) + r_out[k] <= 0.5 * W
        # Broad phase: bounding and inscribed circles of the neighbours in the 3 x 3 cells.
        near = grid.near(cx, cy)
        idx = np.where(near >= 0, near, 0)
        dist = np.hypot(x[idx] - cx[:, None], y[idx] - cy[:, None])
        real = near >= 0
        free &= ~(real & (dist < inner[idx] + inner[k])).any(axis=1)
        pair_t, pair_col = np.nonzero(free[:, None] & real & (dist < r_out[idx] + r_out[k]))
        if pair_t.size:
            free[np.unique(pair_t[_overlaps(k, cx, cy, angles, pair_t, near[pair_t, pair_col],
                                            a_e, b_e, m, local, x, y, ang, pts)])] = False
        hit = np.flatnonzero(free)
        if hit.size:
            t = hit[0]
            x[k], y[k], ang[k] = cx[t], cy[t], angles[t]
            pts[k] = to_global(local[k:k + 1], x[k:k + 1], y[k:k + 1], ang[k:k + 1])[0]
            return True
        nb = min(2 * nb, 256)
    return False


def _overlaps(k, cx, cy, angles, pair_t, other, a_e, b_e, m, local, x, y, ang, pts):
    """Eq (12) both ways for each (candidate pose, neighbour) pair; True where they overlap."""
    mine = to_global(np.broadcast_to(local[k], (len(cx),) + local[k].shape), cx, cy, angles)
    in_them = inside(mine[pair_t], x[other], y[other], a_e[other], b_e[other], m[other],
                     ang[other])
    in_me = inside(pts[other], cx[pair_t], cy[pair_t], np.full(pair_t.size, a_e[k]),
                   np.full(pair_t.size, b_e[k]), np.full(pair_t.size, m[k]), angles[pair_t])
    return in_them.any(axis=1) | in_me.any(axis=1)
