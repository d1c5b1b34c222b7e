"""Walls along an open polyline (flat beds, slope beaches, shelves, vertical side walls): one
wall row on the polyline and dummy layers outside it, with the conventions of geometry.py
(isph_r_method.md 3 and 7). ``polygon_walls`` builds them; ``segment_normals`` and
``polyline_signed_distance`` are the geometry it rests on, also used by the cases to place
fluid against such walls. ``wall_particle_set`` makes the ParticleSet of any wall row and its
dummies (geometry.rectangular_tank uses it too).
"""
import math
from typing import NamedTuple

import numpy as np

from .particles import DUMMY, WALL, ParticleSet

COLINEAR_TOL_DEG = 1e-6     # |fluid angle - 180 deg| up to this: a plain wall particle

# the kinds of wall particle by the vertex they sit at (a segment's inner particles are plain)
_PLAIN = 0                  # on a segment, at an end, or at a vertex with a straight angle
_CONCAVE = 1                # fluid angle below 180 deg (a tank corner, a slope toe)
_CONVEX = 2                 # fluid angle above 180 deg (a slope crest)


def wall_particle_set(wall_x, wall_normal, wall_faces, dummy_x, dummy_parent, dummy_offset, dx,
                      rho0):
    """The ParticleSet of a wall row and its dummies: WALL particles at wall_x (nw, 2) [m] with
    normals wall_normal (nw, 2) and face normals wall_faces (nw, 2, 2), then DUMMY particles at
    dummy_x (nd, 2) [m], each with the index of its parent wall particle in dummy_parent and
    offset dummy_offset = x_d - x_parent (nd, 2) [m]. Every particle has volume dx^2 [m^2] and
    density rho0 [kg/m^3]; gids are 0 (assemble_scene_particles numbers them)."""
    nw = len(wall_x)
    nd = len(dummy_x)
    n = nw + nd
    kind = np.concatenate([np.full(nw, WALL, np.int8), np.full(nd, DUMMY, np.int8)])
    normal = np.zeros((n, 2))
    normal[:nw] = wall_normal
    faces = np.zeros((n, 2, 2))
    faces[:nw] = wall_faces
    parent = np.full(n, -1, np.int64)
    parent[nw:] = dummy_parent
    offset = np.zeros((n, 2))
    offset[nw:] = dummy_offset
    return ParticleSet(x=np.vstack([wall_x, dummy_x]), kind=kind, vol=np.full(n, dx * dx),
                       gid=np.zeros(n, np.int64), rho=np.full(n, rho0), normal=normal,
                       face_normals=faces, parent=parent, offset=offset)


def _point_segment_distance(p, a, b):
    """Euclidean distance from point p to the segment [a, b] (all (2,) arrays)."""
    d = b - a
    t = float(np.dot(p - a, d) / np.dot(d, d))
    t = min(1.0, max(0.0, t))
    return float(np.hypot(*(p - a - t * d)))


def _segments_meet(p1, p2, q1, q2, tol):
    """True when the closed segments [p1, p2] and [q1, q2] cross or come within tol."""
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    if d1 * d2 < 0.0 and d3 * d4 < 0.0:
        return True
    # not properly crossing: the distance between the segments is an endpoint's distance
    return min(_point_segment_distance(p1, q1, q2), _point_segment_distance(p2, q1, q2),
               _point_segment_distance(q1, p1, p2), _point_segment_distance(q2, p1, p2)) <= tol


def _vertex_pseudo_normals(n_seg):
    """Per vertex of the polyline, the direction that decides the side of a point whose nearest
    polyline point is that vertex: n_a + n_b at an inner vertex, the segment normal at an end."""
    m = n_seg.shape[0] + 1
    pseudo = np.zeros((m, 2))
    pseudo[:-1] += n_seg
    pseudo[1:] += n_seg
    return pseudo


def segment_normals(vertices, fluid_side="left"):
    """Unit outward normals (m-1, 2) of the polyline's segments (vertices (m, 2) [m]):
    (t_y, -t_x) for the fluid on the left of the direction of travel t, the opposite for the
    right."""
    v = np.asarray(vertices, dtype=np.float64)
    t = np.diff(v, axis=0)
    t = t / np.linalg.norm(t, axis=1)[:, None]
    sigma = 1.0 if fluid_side == "left" else -1.0
    return sigma * np.column_stack([t[:, 1], -t[:, 0]])


def polyline_signed_distance(points, vertices, n_seg):
    """Signed distance [m] of points (N, 2) [m] to the polyline (vertices (m, 2) [m], outward
    segment normals n_seg (m-1, 2)): |value| is the Euclidean distance to the nearest polyline
    point, positive on the wall side (the side the normals point to), negative on the fluid
    side. Where the nearest point is a segment's interior the side is that segment's; where it
    is a vertex, the side of n_a + n_b (exact for both concave and convex vertices); beyond an
    open end, the end segment's line decides."""
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    a = vertices[:-1]
    d = vertices[1:] - a
    rel = pts[:, None, :] - a[None, :, :]                       # (N, S, 2)
    t = np.einsum("nsk,sk->ns", rel, d) / np.einsum("sk,sk->s", d, d)
    t_clipped = np.clip(t, 0.0, 1.0)
    foot = a[None, :, :] + t_clipped[..., None] * d[None, :, :]
    dist = np.hypot(pts[:, None, 0] - foot[..., 0], pts[:, None, 1] - foot[..., 1])
    s = np.argmin(dist, axis=1)
    rows = np.arange(pts.shape[0])
    dmin = dist[rows, s]
    t_nearest = t[rows, s]
    direction = n_seg[s].copy()
    at_vertex = (t_nearest <= 0.0) | (t_nearest >= 1.0)
    vertex = np.where(t_nearest <= 0.0, s, s + 1)
    direction[at_vertex] = _vertex_pseudo_normals(n_seg)[vertex[at_vertex]]
    side = np.einsum("nk,nk->n", pts - foot[rows, s], direction)
    return np.where(side >= 0.0, dmin, -dmin)


def polygon_walls(vertices, dx, n_dummy=3, rho0=1000.0, fluid_side="left", fluid_point=None):
    """Wall row and dummy layers along an open polyline (flat bed, slope beach, shelf, side
    walls). Returns a ParticleSet of WALL then DUMMY particles (vol = dx^2, rho = rho0, gid 0),
    ready for assemble_scene_particles, with the conventions of rectangular_tank.

    vertices   (m, 2) polyline of the wall [m], m >= 2, open (first and last vertex are ends),
               e.g. a beach tank [(0, H), (0, 0), (x_toe, 0), (x_top, y_top), (L, y_top), (L, H)].
    dx         particle spacing [m]; each segment of length s gets n = max(1, round(s/dx)) equal
               spacings s/n (within half a spacing of dx, as rectangular_tank(exact=False));
               segments shorter than dx/2 are rejected. Dummy layers are dx apart.
    n_dummy    number of dummy layers outside the wall.
    rho0       density of the particles [kg/m^3].
    fluid_side "left" (default) or "right": the fluid lies on that side of the direction of
               travel from vertex 0 to vertex m-1. The example above, listed counter-clockwise
               (down the left wall, along the bed, up the right wall), has the fluid on the left.
    fluid_point optional (x, y) [m] known to be in the fluid; if given it must lie on the fluid
               side of the polyline (ValueError otherwise: reversed vertex order or wrong
               fluid_side). Recommended, it catches the one easy mistake.

    Normals point out of the fluid into the wall; with travel direction t the outward normal
    of a segment is (t_y, -t_x) for fluid on the left. Wall particles sit at the vertices (each
    once) and at the equal spacings between them:
    - on a segment (and at the two end vertices): normal = both face_normals = the segment's
      normal n; dummies x_w + k dx n, k = 1..n_dummy;
    - at an inner vertex joining segment a (incoming) and b (outgoing): normal = bisector
      (n_a + n_b)/|n_a + n_b|, face_normals = (n_a, n_b). With the fluid angle phi (the angle
      between the two segments measured inside the fluid):
        phi within COLINEAR_TOL_DEG of 180 deg: a plain wall particle with the bisector normal;
        phi < 180 deg (concave, a tank corner or a slope toe): the wedge outside, between the
          two faces' dummy strips, is filled with the lattice x_v + k1 dx n_a + k2 dx n_b
          (k1, k2 >= 0, not both 0), limited to the points within n_dummy dx of both face
          lines and within sqrt(2) n_dummy dx of the vertex (for a right angle exactly the
          corner block of rectangular_tank, k1, k2 = 0..n_dummy; for phi < 90 deg the lattice
          is extended so that it still reaches that depth);
        phi > 180 deg (convex, a slope crest): the two faces' strips overlap inside the wall;
          the vertex's own dummies are x_v + k dx normal, along its bisector.
      Vertex dummies are extrapolated with the full gradient from both faces' Neumann data
      (kernels/walls.dummy_values), so any offset is exact for a linear pressure.
    Every dummy's parent is the wall particle that generated it, offset = x_d - x_parent.

    Deletion (deterministic): a candidate dummy is dropped if it lies less than dx/2 inside the
    wall (on the fluid side of the polyline or too near its line; signed distance as in
    polyline_signed_distance) or closer than dx/2 to a wall particle or to an already accepted
    dummy. Candidates are accepted shallow first: in order of |offset| (rounded to 1e-9 dx),
    ties in generation order (along the polyline, then k). The dummies are returned in
    generation order.

    ValueError for: dx <= 0 or not finite, n_dummy not a whole number >= 0, fluid_side not
    "left"/"right", fewer than 2 vertices, non-finite vertices, a zero-length segment, a
    segment shorter than dx/2, a self-intersecting polyline (non-adjacent segments touching or
    crossing, or two consecutive segments folding back onto each other), two wall particles
    closer than dx/2 (segments nearly touching or a fluid angle below ~29 deg), a fluid_point
    on the wall side.
    """
    dx, n_dummy, v = _checked_arguments(vertices, dx, n_dummy, fluid_side)
    d, seg_len, t, tol = _checked_segments(v, dx)
    n_seg = segment_normals(v, fluid_side)
    if fluid_point is not None:
        _check_fluid_point(fluid_point, v, n_seg, tol, fluid_side)
    row = _wall_row(v, d, seg_len, t, n_seg, dx, 1.0 if fluid_side == "left" else -1.0)
    grid = _SpacingGrid(dx)
    grid.add_wall_row(row.x)
    parent, offset = _candidate_dummies(row, n_dummy, dx)
    parent, offset, dummy_x = _accepted_dummies(parent, offset, row.x, v, n_seg, dx, grid)
    faces = np.stack([np.array(row.face_a), np.array(row.face_b)], axis=1)
    return wall_particle_set(row.x, np.array(row.normal), faces, dummy_x, parent, offset, dx,
                             rho0)


def _checked_arguments(vertices, dx, n_dummy, fluid_side):
    """(dx as a float, n_dummy as an int, the vertices as an (m, 2) float array), or ValueError
    for a bad value (see polygon_walls)."""
    try:
        dx = float(dx)
    except (TypeError, ValueError):
        raise ValueError(f"dx = {dx!r} is not a number") from None
    if not (math.isfinite(dx) and dx > 0.0):
        raise ValueError(f"dx = {dx!r} must be a positive, finite particle spacing")
    if isinstance(n_dummy, bool) or int(n_dummy) != n_dummy or n_dummy < 0:
        raise ValueError(f"n_dummy = {n_dummy!r} must be a whole number >= 0")
    n_dummy = int(n_dummy)
    if fluid_side not in ("left", "right"):
        raise ValueError(f"fluid_side = {fluid_side!r} must be 'left' or 'right' (of the "
                         f"direction of travel along the vertices)")
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2:
        raise ValueError(f"vertices must be an (m, 2) array of points, got shape {v.shape}")
    m = v.shape[0]
    if m < 2:
        raise ValueError(f"a wall polyline needs at least 2 vertices, got {m}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"vertices contain non-finite values: {v.tolist()}")
    return dx, n_dummy, v


def _checked_segments(v, dx):
    """(segment vectors d, their lengths [m], unit tangents t, the length tolerance [m]) of the
    polyline v, or ValueError for a segment of zero length or shorter than dx/2 and for a
    polyline that is not simple (consecutive segments folding back, others meeting)."""
    m = v.shape[0]
    d = v[1:] - v[:-1]
    seg_len = np.hypot(d[:, 0], d[:, 1])
    scale = max(float(np.ptp(v, axis=0).max()), dx)
    tol = 1e-9 * scale
    for i, s in enumerate(seg_len):
        where = f"segment {i} from vertex {i} {tuple(v[i].tolist())} to vertex {i + 1} " \
                f"{tuple(v[i + 1].tolist())}"
        if s <= tol:
            raise ValueError(f"{where} has zero length ({s:g} m)")
        if s < 0.5 * dx * (1.0 - 1e-12):
            raise ValueError(f"{where} is {s:g} m long, shorter than dx/2 = {0.5 * dx:g} m; "
                             f"merge the two vertices or choose a smaller dx")
    t = d / seg_len[:, None]
    for k in range(1, m - 1):
        ta, tb = t[k - 1], t[k]
        if abs(ta[0] * tb[1] - ta[1] * tb[0]) <= 1e-12 and float(np.dot(ta, tb)) < 0.0:
            raise ValueError(f"self-intersecting polyline: segments {k - 1} and {k} fold back "
                             f"onto each other at vertex {k} {tuple(v[k].tolist())}")
    for i in range(m - 1):
        for j in range(i + 2, m - 1):
            if _segments_meet(v[i], v[i + 1], v[j], v[j + 1], tol):
                raise ValueError(f"self-intersecting polyline: segment {i} "
                                 f"{tuple(v[i].tolist())}-{tuple(v[i + 1].tolist())} meets "
                                 f"segment {j} {tuple(v[j].tolist())}-{tuple(v[j + 1].tolist())}")
    return d, seg_len, t, tol


def _check_fluid_point(fluid_point, v, n_seg, tol, fluid_side):
    """ValueError unless fluid_point lies on the fluid side of the polyline v."""
    point = np.asarray(fluid_point, dtype=np.float64).reshape(2)
    signed = float(polyline_signed_distance(point[None, :], v, n_seg)[0])
    if signed >= -tol:
        raise ValueError(f"fluid_point {tuple(point.tolist())} is not on the fluid side "
                         f"({fluid_side!r} of the direction of travel) of the polyline "
                         f"(signed distance {signed:g} m into the wall): reverse the vertex "
                         f"order or pass the other fluid_side")


class _WallRow(NamedTuple):
    """The wall particles of a polyline, in order along it: positions [m] and, per particle,
    the normal, the two face normals and the vertex kind (lists; x an (nw, 2) array once
    complete)."""
    x: list
    normal: list
    face_a: list
    face_b: list
    vertex_kind: list

    def add(self, x, normal, face_a, face_b, vertex_kind):
        """Appends one wall particle."""
        for column, value in zip(self, (x, normal, face_a, face_b, vertex_kind)):
            column.append(value)


def _wall_row(v, d, seg_len, t, n_seg, dx, sigma):
    """The wall particles at the vertices of v (each once) and at the equal spacings between
    them (see polygon_walls); sigma is +1 for the fluid on the left, -1 on the right."""
    row = _WallRow([], [], [], [], [])
    m = v.shape[0]
    for i in range(m - 1):
        n_spacings = max(1, int(round(seg_len[i] / dx)))
        _add_vertex(row, i, v, t, n_seg, sigma)
        for j in range(1, n_spacings):
            row.add(v[i] + d[i] * (j / n_spacings), n_seg[i], n_seg[i], n_seg[i], _PLAIN)
    _add_vertex(row, m - 1, v, t, n_seg, sigma)
    return row._replace(x=np.array(row.x))


def _add_vertex(row, k, v, t, n_seg, sigma):
    """Appends the wall particle at vertex k: the segment's normal at an end, else the
    bisector, with both faces' normals where the vertex is a corner."""
    m = v.shape[0]
    if k == 0 or k == m - 1:
        n = n_seg[0] if k == 0 else n_seg[-1]
        row.add(v[k], n, n, n, _PLAIN)
        return
    na, nb = n_seg[k - 1], n_seg[k]
    ta, tb = t[k - 1], t[k]
    turn = math.atan2(ta[0] * tb[1] - ta[1] * tb[0], float(np.dot(ta, tb)))
    phi = math.pi - sigma * turn                  # fluid angle in (0, 2 pi)
    bisector = (na + nb) / np.hypot(*(na + nb))
    if abs(phi - math.pi) <= math.radians(COLINEAR_TOL_DEG):
        row.add(v[k], bisector, bisector, bisector, _PLAIN)
    else:
        row.add(v[k], bisector, na, nb, _CONCAVE if phi < math.pi else _CONVEX)


class _SpacingGrid:
    """A spatial hash of the accepted particles in cells of dx/2 (so a pair closer than dx/2
    lies in adjacent cells), to refuse particles closer than dx/2 to an accepted one."""

    def __init__(self, dx):
        self.dx = dx
        self.r_min = 0.5 * dx * (1.0 - 1e-9)
        self.cell = 0.5 * dx
        self.cells = {}

    def key(self, p):
        """The cell of the point p [m]."""
        return (int(math.floor(p[0] / self.cell)), int(math.floor(p[1] / self.cell)))

    def too_close(self, p):
        """An accepted particle closer than dx/2 to p, or None."""
        cx, cy = self.key(p)
        for ix in (cx - 1, cx, cx + 1):
            for iy in (cy - 1, cy, cy + 1):
                for q in self.cells.get((ix, iy), ()):
                    if (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 < self.r_min * self.r_min:
                        return q
        return None

    def add(self, p):
        """Accepts the particle at p [m]."""
        self.cells.setdefault(self.key(p), []).append(p)

    def add_wall_row(self, wall_x):
        """Accepts the wall particles wall_x (nw, 2) [m]; ValueError if two are closer than
        dx/2 (non-adjacent segments nearly touch or a fluid angle is too sharp)."""
        dx = self.dx
        for p in wall_x:
            q = self.too_close(p)
            if q is not None:
                raise ValueError(f"wall particles at {tuple(p.tolist())} and "
                                 f"{tuple(q.tolist())} are closer than dx/2 = {0.5 * dx:g} m: "
                                 f"non-adjacent segments nearly touch or a fluid angle is too "
                                 f"sharp for dx = {dx:g} m")
            self.add(p)


def _candidate_dummies(row, n_dummy, dx):
    """The candidate dummies in generation order (along the polyline, then k): lists of their
    parent wall particles and offsets [m] (see polygon_walls)."""
    depth = n_dummy * dx
    parent, offset = [], []
    for w in range(len(row.x)):
        na, nb = row.face_a[w], row.face_b[w]
        if row.vertex_kind[w] == _PLAIN or row.vertex_kind[w] == _CONVEX:
            for k in range(1, n_dummy + 1):
                parent.append(w)
                offset.append(k * dx * row.normal[w])
            continue
        c = float(np.dot(na, nb))                    # cos of the outside wedge's angle
        if c >= -1e-9:
            kmax = n_dummy
        else:
            kmax = int(math.ceil(math.sqrt(2.0) * n_dummy / math.sqrt(max(1.0 - c * c, 1e-12))))
        for k1 in range(kmax + 1):
            for k2 in range(kmax + 1):
                if k1 == 0 and k2 == 0:
                    continue
                o = k1 * dx * na + k2 * dx * nb
                r_lim = depth * (1 + 1e-9)
                if (float(np.dot(o, na)) <= r_lim and float(np.dot(o, nb)) <= r_lim
                        and float(np.hypot(*o)) <= math.sqrt(2.0) * r_lim):
                    parent.append(w)
                    offset.append(o)
    return parent, offset


def _accepted_dummies(parent, offset, wall_x, v, n_seg, dx, grid):
    """The candidates that pass the deletion rule of polygon_walls, shallow first, returned in
    generation order: (parent indices, offsets [m], positions [m]) as arrays."""
    nc = len(parent)
    if not nc:
        return np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2))
    parent = np.array(parent, np.int64)
    offset = np.array(offset)
    cand_x = wall_x[parent] + offset
    signed = polyline_signed_distance(cand_x, v, n_seg)
    depth = np.round(np.hypot(offset[:, 0], offset[:, 1]) / dx, 9)
    order = np.lexsort((np.arange(nc), depth))
    keep = np.zeros(nc, bool)
    for c in order:
        if signed[c] < grid.r_min:
            continue
        p = cand_x[c]
        if grid.too_close(p) is not None:
            continue
        grid.add(p)
        keep[c] = True
    return parent[keep], offset[keep], cand_x[keep]
