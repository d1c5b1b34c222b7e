"""Geometry builders: fluid blocks, rectangular tanks and polyline walls (one wall row plus
dummy layers; polygon_walls for slope beaches, shelves and other straight-segment walls).

Conventions (isph_r_method.md 3 and 7): the wall row lies on the boundary with spacing dx, the
tank's inner bottom-left corner is at (0, 0), normals point out of the fluid into the wall, and
each dummy is the image x_w + k dx n_face of a parent wall particle. At a corner the wall
particle gets the bisector normal for its own Neumann row and keeps both face normals; the
dummies of the corner block (k1 dx, k2 dx outside both faces) take the corner as parent and are
extrapolated with the full gradient from both faces' Neumann data.
"""
import math
from typing import NamedTuple, Optional

import numpy as np

from .particles import DUMMY, FLUID, WALL, ParticleSet


WHOLE_TOL = 1e-6     # relative: length/dx within this of a whole number k counts as k spacings


def _nearest_count(length, dx):
    """(length/dx, the nearest whole number of spacings at least 1, whether it is whole)."""
    n = length / dx
    k = max(1, int(round(n)))
    return n, k, abs(n - k) <= WHOLE_TOL * max(1.0, n)


def lattice_count(length, dx, what):
    """Number of spacings dx in length, which must be a whole number (at least 1) to within
    1e-6 relative; ValueError naming ``what`` otherwise. For builders that need exactness
    (rectangular_tank with exact=True); a case filling a length with fluid uses lattice_fill."""
    n, k, whole = _nearest_count(length, dx)
    if not whole:
        raise ValueError(f"{what} = {length:g} m is not a whole number of particle spacings "
                         f"dx = {dx:g} m ({n:.4f}); choose dx so that it divides {length:g}")
    return k


class LatticeFill(NamedTuple):
    count: int                 # whole number of spacings dx, at least 1
    length: float              # the length filled: count dx, or the requested one when whole
    warning: Optional[str]     # None when the requested length was whole, else the message


def lattice_fill(length, dx, option, result, unit="particles"):
    """Fills ``length`` with the nearest whole number of spacings dx (at least 1) instead of
    refusing a length that is not a whole number of them: the particles stay on the dx
    lattice with volume dx^2, so the size really filled is count dx.

    Returns LatticeFill(count, length, warning). When the requested length is a whole number
    of spacings to within 1e-6 relative, length is the requested length itself (not count dx,
    which may differ in the last bit: such runs stay bitwise what they were) and warning is
    None; otherwise length = count dx and warning is one line for the user, e.g.
      warning: --l 1 m is not a whole number of spacings dx = 0.03 m (33.33); filled with 33
      particles: the column is 0.99 m wide (-1.0 %)
    option names the input ("--l"), result describes the size filled with {} for its value
    in m ("the column is {} m wide"), unit what count counts ("particles", "spacings").
    Checking the count (too few particles, a column taller than its tank) is the caller's."""
    n, k, whole = _nearest_count(length, dx)
    if whole:
        return LatticeFill(k, length, None)
    actual = k * dx
    digits = 2                  # enough digits to show that n is not k
    while digits < 8 and f"{n:.{digits}f}" == f"{k:.{digits}f}":
        digits += 1
    rel = 100.0 * (actual / length - 1.0) if length > 0 else math.inf
    rel_text = f"{rel:+.1f}" if abs(rel) >= 0.05 else f"{rel:+.1e}"
    return LatticeFill(k, actual, f"warning: {option} {length:g} m is not a whole number of "
                       f"spacings dx = {dx:g} m ({n:.{digits}f}); filled with {k} {unit}: "
                       f"{result.format(f'{actual:g}')} ({rel_text} %)")


def fluid_block(x0, y0, nx, ny, dx, rho0, jitter=0.0, rng=None, keep_top_row_height=False):
    """nx * ny fluid particles at (x0 + i dx, y0 + j dx), each of volume dx^2 (mass rho0 dx^2).

    jitter > 0 moves each coordinate by a uniform random amount in [-jitter, jitter] * dx (a
    disordered cloud for testing); keep_top_row_height leaves the top row's y unchanged so a
    free surface stays flat."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    x = np.column_stack([x0 + i.ravel() * dx, y0 + j.ravel() * dx])
    if jitter > 0.0:
        rng = rng or np.random.default_rng(0)
        d = rng.uniform(-jitter, jitter, size=x.shape) * dx
        if keep_top_row_height:
            d[j.ravel() == ny - 1, 1] = 0.0
        x = x + d
    n = x.shape[0]
    top = (j.ravel() == ny - 1)
    ps = ParticleSet(x=x, kind=np.full(n, FLUID, np.int8), vol=np.full(n, dx * dx),
                     gid=np.zeros(n, np.int64), rho=np.full(n, rho0))
    return ps, top


def rectangular_tank(length, height, dx, n_dummy=3, rho0=1000.0, exact=True, closed=False):
    """Rectangular tank, inner corner at (0, 0): bottom wall row y = 0 for x in [0, length],
    side rows x = 0 and x = length for y in (0, height], n_dummy dummy layers outside; with
    closed=True a roof row y = height as well (its two corners like the bottom ones). With
    exact=False the length and height need not be whole multiples of dx: the wall
    rows take the nearest whole number of spacings (each within half a spacing of dx; e.g. the
    seed's tank of 5.366 h). Returns a ParticleSet of WALL then DUMMY particles."""
    if exact:
        nxw = lattice_count(length, dx, "tank length")
        nyw = lattice_count(height, dx, "tank height")
    else:
        nxw = max(1, int(round(length / dx)))
        nyw = max(1, int(round(height / dx)))
    sx, sy = length / nxw, height / nyw
    walls = []       # (x, y, nx, ny, face_a, face_b)
    left, right, down = (-1.0, 0.0), (1.0, 0.0), (0.0, -1.0)
    s = 1.0 / math.sqrt(2.0)
    for i in range(nxw + 1):
        if i == 0:
            walls.append((0.0, 0.0, (-s, -s), left, down))
        elif i == nxw:
            walls.append((length, 0.0, (s, -s), right, down))
        else:
            walls.append((i * sx, 0.0, down, down, down))
    up = (0.0, 1.0)
    for j in range(1, nyw + 1):
        if closed and j == nyw:
            walls.append((0.0, j * sy, (-s, s), left, up))
            walls.append((length, j * sy, (s, s), right, up))
            continue
        walls.append((0.0, j * sy, left, left, left))
        walls.append((length, j * sy, right, right, right))
    if closed:
        for i in range(1, nxw):
            walls.append((i * sx, height, up, up, up))
    nw = len(walls)
    xw = np.array([[w[0], w[1]] for w in walls])
    normal = np.array([w[2] for w in walls])
    faces = np.array([[w[3], w[4]] for w in walls])
    xd, par, off = [], [], []
    for w, (x, y, _, fa, fb) in enumerate(walls):
        if fa == fb:
            for k in range(1, n_dummy + 1):
                o = (k * dx * fa[0], k * dx * fa[1])
                xd.append((x + o[0], y + o[1])); par.append(w); off.append(o)
        else:  # corner: the two face rows and the block between them
            for k1 in range(0, n_dummy + 1):
                for k2 in range(0, n_dummy + 1):
                    if k1 == 0 and k2 == 0:
                        continue
                    o = (k1 * dx * fa[0] + k2 * dx * fb[0], k1 * dx * fa[1] + k2 * dx * fb[1])
                    xd.append((x + o[0], y + o[1])); par.append(w); off.append(o)
    nd = len(xd)
    n = nw + nd
    kind = np.concatenate([np.full(nw, WALL, np.int8), np.full(nd, DUMMY, np.int8)])
    normal_all = np.zeros((n, 2)); normal_all[:nw] = normal
    faces_all = np.zeros((n, 2, 2)); faces_all[:nw] = faces
    parent = np.full(n, -1, np.int64); parent[nw:] = par
    offset = np.zeros((n, 2)); offset[nw:] = off
    return ParticleSet(x=np.vstack([xw, np.array(xd)]), kind=kind, vol=np.full(n, dx * dx),
                       gid=np.zeros(n, np.int64), rho=np.full(n, rho0), normal=normal_all,
                       face_normals=faces_all, parent=parent, offset=offset)


def assemble_scene_particles(parts):
    """Concatenates builder outputs and numbers the global ids 0..n-1 in that order."""
    ps = ParticleSet.concat(parts)
    ps.gid[:] = np.arange(len(ps))
    return ps


# ---------------------------------------------------------------------------------------------
# General polyline walls (flat beds, slopes, shelves, vertical side walls)
# ---------------------------------------------------------------------------------------------

COLINEAR_TOL_DEG = 1e-6     # |fluid angle - 180 deg| up to this: a plain wall particle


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
    pn = np.zeros((m, 2))
    pn[:-1] += n_seg
    pn[1:] += n_seg
    return pn


def segment_normals(vertices, fluid_side="left"):
    """Unit outward normals (m-1, 2) of the polyline's segments: (t_y, -t_x) for the fluid on
    the left of the direction of travel t, the opposite for the right."""
    v = np.asarray(vertices, dtype=np.float64)
    t = np.diff(v, axis=0)
    t = t / np.linalg.norm(t, axis=1)[:, None]
    sigma = 1.0 if fluid_side == "left" else -1.0
    return sigma * np.column_stack([t[:, 1], -t[:, 0]])


def polyline_signed_distance(points, vertices, n_seg):
    """Signed distance of points (N, 2) to the polyline (vertices (m, 2), outward segment
    normals n_seg (m-1, 2)): |value| is the Euclidean distance to the nearest polyline point,
    positive on the wall side (the side the normals point to), negative on the fluid side.
    Where the nearest point is a segment's interior the side is that segment's; where it is a
    vertex, the side of n_a + n_b (exact for both concave and convex vertices); beyond an open
    end, the end segment's line decides."""
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    a = vertices[:-1]
    d = vertices[1:] - a
    rel = pts[:, None, :] - a[None, :, :]                       # (N, S, 2)
    t = np.einsum("nsk,sk->ns", rel, d) / np.einsum("sk,sk->s", d, d)
    tc = np.clip(t, 0.0, 1.0)
    foot = a[None, :, :] + tc[..., None] * d[None, :, :]
    dist = np.hypot(pts[:, None, 0] - foot[..., 0], pts[:, None, 1] - foot[..., 1])
    s = np.argmin(dist, axis=1)
    rows = np.arange(pts.shape[0])
    dmin = dist[rows, s]
    ts = t[rows, s]
    direction = n_seg[s].copy()
    at_vertex = (ts <= 0.0) | (ts >= 1.0)
    vidx = np.where(ts <= 0.0, s, s + 1)
    direction[at_vertex] = _vertex_pseudo_normals(n_seg)[vidx[at_vertex]]
    side = np.einsum("nk,nk->n", pts - foot[rows, s], direction)
    return np.where(side >= 0.0, dmin, -dmin)


def polygon_walls(vertices, dx, n_dummy=3, rho0=1000.0, fluid_side="left", fluid_point=None):
    """Wall row and dummy layers along an open polyline (flat bed, slope beach, shelf, side
    walls). Returns a ParticleSet of WALL then DUMMY particles (vol = dx^2, rho = rho0, gid 0),
    ready for assemble_scene_particles, with the conventions of rectangular_tank.

    vertices   (m, 2) polyline of the wall, m >= 2, open (first and last vertex are ends), e.g.
               a beach tank [(0, H), (0, 0), (x_toe, 0), (x_top, y_top), (L, y_top), (L, H)].
    dx         particle spacing; each segment of length s gets n = max(1, round(s/dx)) equal
               spacings s/n (within half a spacing of dx, as rectangular_tank(exact=False));
               segments shorter than dx/2 are rejected. Dummy layers are dx apart.
    n_dummy    number of dummy layers outside the wall.
    fluid_side "left" (default) or "right": the fluid lies on that side of the direction of
               travel from vertex 0 to vertex m-1. The example above, listed counter-clockwise
               (down the left wall, along the bed, up the right wall), has the fluid on the left.
    fluid_point optional (x, y) known to be in the fluid; if given it must lie on the fluid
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
    sigma = 1.0 if fluid_side == "left" else -1.0
    n_seg = segment_normals(v, fluid_side)

    # simple polyline: consecutive segments must not fold back, the others must not meet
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

    if fluid_point is not None:
        fp = np.asarray(fluid_point, dtype=np.float64).reshape(2)
        sd = float(polyline_signed_distance(fp[None, :], v, n_seg)[0])
        if sd >= -tol:
            raise ValueError(f"fluid_point {tuple(fp.tolist())} is not on the fluid side "
                             f"({fluid_side!r} of the direction of travel) of the polyline "
                             f"(signed distance {sd:g} m into the wall): reverse the vertex "
                             f"order or pass the other fluid_side")

    # wall particles: (position, normal, face_a, face_b, vertex type)
    R = n_dummy * dx
    wx, wn, wfa, wfb, wtype = [], [], [], [], []     # wtype: 0 plain, 1 concave, 2 convex

    def add_vertex(k):
        if k == 0 or k == m - 1:
            n = n_seg[0] if k == 0 else n_seg[-1]
            wx.append(v[k]); wn.append(n); wfa.append(n); wfb.append(n); wtype.append(0)
            return
        na, nb = n_seg[k - 1], n_seg[k]
        ta, tb = t[k - 1], t[k]
        turn = math.atan2(ta[0] * tb[1] - ta[1] * tb[0], float(np.dot(ta, tb)))
        phi = math.pi - sigma * turn                  # fluid angle in (0, 2 pi)
        bis = (na + nb) / np.hypot(*(na + nb))
        wx.append(v[k]); wn.append(bis)
        if abs(phi - math.pi) <= math.radians(COLINEAR_TOL_DEG):
            wfa.append(bis); wfb.append(bis); wtype.append(0)
        else:
            wfa.append(na); wfb.append(nb); wtype.append(1 if phi < math.pi else 2)

    for i in range(m - 1):
        n_sp = max(1, int(round(seg_len[i] / dx)))
        add_vertex(i)
        for j in range(1, n_sp):
            wx.append(v[i] + d[i] * (j / n_sp))
            wn.append(n_seg[i]); wfa.append(n_seg[i]); wfb.append(n_seg[i]); wtype.append(0)
    add_vertex(m - 1)
    xw = np.array(wx)
    nw = xw.shape[0]

    # spatial hash of accepted particles (cells of dx/2: a closer pair is in adjacent cells)
    r_min = 0.5 * dx * (1.0 - 1e-9)
    cell = 0.5 * dx
    grid = {}

    def key(p):
        return (int(math.floor(p[0] / cell)), int(math.floor(p[1] / cell)))

    def too_close(p):
        """An accepted particle closer than dx/2 to p, or None."""
        cx, cy = key(p)
        for ix in (cx - 1, cx, cx + 1):
            for iy in (cy - 1, cy, cy + 1):
                for q in grid.get((ix, iy), ()):
                    if (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 < r_min * r_min:
                        return q
        return None

    for w in range(nw):
        q = too_close(xw[w])
        if q is not None:
            raise ValueError(f"wall particles at {tuple(xw[w].tolist())} and "
                             f"{tuple(q.tolist())} are closer than dx/2 = {0.5 * dx:g} m: "
                             f"non-adjacent segments nearly touch or a fluid angle is too "
                             f"sharp for dx = {dx:g} m")
        grid.setdefault(key(xw[w]), []).append(xw[w])

    # candidate dummies in generation order
    cpar, coff = [], []
    for w in range(nw):
        na, nb = wfa[w], wfb[w]
        if wtype[w] == 0 or wtype[w] == 2:
            for k in range(1, n_dummy + 1):
                cpar.append(w); coff.append(k * dx * wn[w])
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
                r_lim = R * (1 + 1e-9)
                if (float(np.dot(o, na)) <= r_lim and float(np.dot(o, nb)) <= r_lim
                        and float(np.hypot(*o)) <= math.sqrt(2.0) * r_lim):
                    cpar.append(w); coff.append(o)
    nc = len(cpar)
    if nc:
        cpar = np.array(cpar, np.int64)
        coff = np.array(coff)
        cx = xw[cpar] + coff
        sd = polyline_signed_distance(cx, v, n_seg)
        depth = np.round(np.hypot(coff[:, 0], coff[:, 1]) / dx, 9)
        order = np.lexsort((np.arange(nc), depth))
        keep = np.zeros(nc, bool)
        for c_i in order:
            if sd[c_i] < r_min:
                continue
            p = cx[c_i]
            if too_close(p) is not None:
                continue
            grid.setdefault(key(p), []).append(p)
            keep[c_i] = True
        cpar, coff, cx = cpar[keep], coff[keep], cx[keep]
    else:
        cpar, coff, cx = np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2))

    nd = cx.shape[0]
    n = nw + nd
    kind = np.concatenate([np.full(nw, WALL, np.int8), np.full(nd, DUMMY, np.int8)])
    normal = np.zeros((n, 2)); normal[:nw] = np.array(wn)
    faces = np.zeros((n, 2, 2)); faces[:nw, 0] = np.array(wfa); faces[:nw, 1] = np.array(wfb)
    parent = np.full(n, -1, np.int64); parent[nw:] = cpar
    offset = np.zeros((n, 2)); offset[nw:] = coff
    return ParticleSet(x=np.vstack([xw, cx]), kind=kind, vol=np.full(n, dx * dx),
                       gid=np.zeros(n, np.int64), rho=np.full(n, rho0), normal=normal,
                       face_normals=faces, parent=parent, offset=offset)
