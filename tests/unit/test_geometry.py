"""polygon_walls (polyline walls: flat bed, slope beach, shelf, side walls) against
rectangular_tank, geometric checks on slope tanks, dummy extrapolation, bad input."""
import math

import numpy as np
import pytest

from isph_petsc.geometry import assemble_scene_particles, fluid_block, rectangular_tank
from isph_petsc.kernels.walls import dummy_values
from isph_petsc.particles import DUMMY, WALL
from isph_petsc.polyline_walls import polygon_walls, polyline_signed_distance, segment_normals

DX = 0.02
N_DUMMY = 3
H = 0.6            # side-wall height of the test tanks
X_TOE = 1.0


def slope_tank(alpha_deg, y_top, shelf):
    """Open beach tank: left wall, flat bed to the toe, slope alpha up to y_top, then either a
    shelf of 0.4 m and the right wall or the right wall straight away. Listed counter-clockwise
    (fluid on the left)."""
    a = math.radians(alpha_deg)
    x_top = X_TOE + y_top / math.tan(a)
    if shelf:
        return [(0.0, H), (0.0, 0.0), (X_TOE, 0.0), (x_top, y_top), (x_top + 0.4, y_top),
                (x_top + 0.4, H)]
    return [(0.0, H), (0.0, 0.0), (X_TOE, 0.0), (x_top, y_top), (x_top, H)]


SLOPE_TANKS = {
    "15deg_shelf": (15.0, 0.3, True),      # concave toe (165 deg), convex crest (195 deg)
    "15deg_wall": (15.0, 0.3, False),      # slope meets the right wall: a 105 deg corner
    "1to34.7_shelf": (math.degrees(math.atan(1.0 / 34.7)), 0.08, True),   # the gentle preset
}
FLUID_POINT = (0.5, 0.4)


def inside_polygon(points, poly):
    """Even-odd ray casting against the closed polygon poly (independent of the builder)."""
    poly = np.asarray(poly, float)
    x, y = points[:, 0], points[:, 1]
    inside = np.zeros(points.shape[0], bool)
    for (x1, y1), (x2, y2) in zip(poly, np.roll(poly, -1, axis=0)):
        crosses = (y1 > y) != (y2 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
        inside ^= crosses & (x < xc)
    return inside


def distance_to_polyline(points, poly):
    poly = np.asarray(poly, float)
    best = np.full(points.shape[0], np.inf)
    for a, b in zip(poly[:-1], poly[1:]):
        d = b - a
        t = np.clip((points - a) @ d / (d @ d), 0.0, 1.0)
        best = np.minimum(best, np.hypot(*(points - a - t[:, None] * d).T))
    return best


def nearest_distance(points, cloud, exclude_self=False):
    """For each point the distance to the nearest point of cloud (chunked brute force)."""
    out = np.full(points.shape[0], np.inf)
    for c in range(0, points.shape[0], 400):
        d = np.sqrt(((points[c:c + 400, None, :] - cloud[None, :, :]) ** 2).sum(-1))
        if exclude_self:
            d[np.arange(d.shape[0]), np.arange(c, c + d.shape[0])] = np.inf
        out[c:c + 400] = d.min(axis=1)
    return out


def rounded(a, nd=9):
    return tuple(np.round(np.asarray(a, float).ravel(), nd).tolist())


def describe(ps):
    """The builder output as order-free sets: per wall particle (position, normal, unordered
    face-normal pair), per dummy (position, parent's position, offset)."""
    walls = sorted(rounded(np.concatenate([ps.x[i], ps.normal[i],
                                           *sorted(map(tuple, ps.face_normals[i]))]))
                   for i in np.flatnonzero(ps.kind == WALL))
    dummies = sorted(rounded(np.concatenate([ps.x[d], ps.x[ps.parent[d]], ps.offset[d]]))
                     for d in np.flatnonzero(ps.kind == DUMMY))
    return walls, dummies


@pytest.mark.parametrize("length,height,dx,n_dummy", [(1.0, 0.5, 0.05, 3), (0.4, 0.3, 0.1, 2)])
def test_open_rectangle_reproduces_rectangular_tank(length, height, dx, n_dummy):
    # The right-angle case must be the existing, validated tank layout (hydrostatics exact to
    # solver tolerance, isph_r_method.md 3): same particles, normals, face normals, and per
    # dummy the same parent and offset. Face-normal pairs are compared unordered (the builder
    # lists them incoming/outgoing, rectangular_tank side/bed; dummy_values is symmetric in
    # the pair) and particles as sorted sets (the order is not part of the contract).
    ref = rectangular_tank(length, height, dx, n_dummy=n_dummy, rho0=998.0, exact=True)
    poly = [(0.0, height), (0.0, 0.0), (length, 0.0), (length, height)]
    new = polygon_walls(poly, dx, n_dummy=n_dummy, rho0=998.0)
    assert new.n_wall == ref.n_wall and new.n_dummy == ref.n_dummy
    assert np.all(new.kind[:new.n_wall] == WALL) and np.all(new.kind[new.n_wall:] == DUMMY)
    ref_w, ref_d = describe(ref)
    new_w, new_d = describe(new)
    assert np.allclose(np.array(new_w), np.array(ref_w), rtol=0, atol=1e-12)
    assert np.allclose(np.array(new_d), np.array(ref_d), rtol=0, atol=1e-12)
    # the same tank listed clockwise with the fluid on the right is the same tank
    rev = polygon_walls(poly[::-1], dx, n_dummy=n_dummy, rho0=998.0, fluid_side="right")
    rev_w, rev_d = describe(rev)
    assert np.allclose(np.array(rev_w), np.array(ref_w), rtol=0, atol=1e-12)
    assert np.allclose(np.array(rev_d), np.array(ref_d), rtol=0, atol=1e-12)
    # the per-particle fields assemble_scene_particles and the solver rely on
    assert np.all(new.vol == dx * dx) and np.all(new.rho == 998.0) and np.all(new.gid == 0)
    assert np.all(new.parent[:new.n_wall] == -1) and np.all(new.parent[new.n_wall:] < new.n_wall)


@pytest.mark.parametrize("name", list(SLOPE_TANKS))
def test_slope_tank_layout(name):
    alpha_deg, y_top, shelf = SLOPE_TANKS[name]
    a = math.radians(alpha_deg)
    poly = slope_tank(alpha_deg, y_top, shelf)
    ps = polygon_walls(poly, DX, n_dummy=N_DUMMY, fluid_point=FLUID_POINT)
    w = ps.kind == WALL
    dm = ps.kind == DUMMY
    xw, nw = ps.x[w], ps.normal[w]
    x_top = poly[3][0]
    R = N_DUMMY * DX

    # unit normals (the Neumann rows use n as a direction), face normals too
    assert np.allclose(np.hypot(*nw.T), 1.0, atol=1e-12)
    assert np.allclose(np.linalg.norm(ps.face_normals[w], axis=2), 1.0, atol=1e-12)
    # outward: every wall particle is seen from the fluid point with its normal pointing away
    # (the tank is star-shaped about that point) ...
    assert np.all(np.einsum("ij,ij->i", xw - np.array(FLUID_POINT), nw) > 0.0)
    # ... and locally: a quarter spacing back along -n is fluid, along +n is wall (the open
    # top ends lie on the closing edge of the test polygon, so they are left out)
    below_top = xw[:, 1] < H - DX
    assert np.all(inside_polygon(xw[below_top] - 0.25 * DX * nw[below_top], poly))
    assert not np.any(inside_polygon(xw[below_top] + 0.25 * DX * nw[below_top], poly))

    # slope: wall particles on the slope line, spacing within half a spacing of dx (and equal),
    # normal and both face normals (sin a, -cos a) (isph_r_method.md 6, "Slope beach")
    on_slope = w & (ps.x[:, 0] > X_TOE + 1e-9) & (ps.x[:, 0] < x_top - 1e-9) & (ps.x[:, 1] > 1e-9)
    xs = ps.x[on_slope]
    assert xs.shape[0] >= 5
    t_slope = np.array([math.cos(a), math.sin(a)])
    n_slope = np.array([math.sin(a), -math.cos(a)])
    assert np.allclose((xs - np.array([X_TOE, 0.0])) @ n_slope, 0.0, atol=1e-12)
    chain = np.vstack([[X_TOE, 0.0], xs[np.argsort(xs @ t_slope)], [x_top, y_top]])
    gaps = np.hypot(*np.diff(chain, axis=0).T)
    assert np.all(np.abs(gaps - DX) <= 0.5 * DX) and np.ptp(gaps) < 1e-9
    assert np.allclose(ps.normal[on_slope], n_slope, atol=1e-12)
    assert np.allclose(ps.face_normals[on_slope], n_slope, atol=1e-12)

    # vertices: bisector normal and the two faces' normals (corner extrapolation)
    bed = np.array([0.0, -1.0])
    vertex_faces = [((X_TOE, 0.0), bed, n_slope)]                       # concave toe
    if shelf:
        vertex_faces.append(((x_top, y_top), n_slope, bed))             # convex crest
    else:
        vertex_faces.append(((x_top, y_top), n_slope, np.array([1.0, 0.0])))
    for pos, na, nb in vertex_faces:
        i = np.flatnonzero(w & (np.hypot(*(ps.x - np.array(pos)).T) < 1e-12))
        assert i.shape[0] == 1, pos                                     # each vertex once
        i = i[0]
        assert np.allclose(ps.normal[i], (na + nb) / np.linalg.norm(na + nb), atol=1e-12)
        assert np.allclose(ps.face_normals[i], [na, nb], atol=1e-12)

    # no two particles closer than dx/2 (they would nearly coincide in the kernel sums)
    assert nearest_distance(ps.x, ps.x, exclude_self=True).min() >= 0.5 * DX * (1 - 1e-9)
    # no dummy inside the fluid, every dummy at least dx/2 into the wall, none deeper than the
    # corner block (sqrt(2) n_dummy dx)
    assert not np.any(inside_polygon(ps.x[dm], poly))
    dist = distance_to_polyline(ps.x[dm], poly)
    assert dist.min() >= 0.5 * DX * (1 - 1e-9)
    assert dist.max() <= math.sqrt(2) * R * (1 + 1e-9)
    sd = polyline_signed_distance(ps.x[dm], np.array(poly), segment_normals(poly))
    assert np.allclose(sd, dist, atol=1e-12)       # the builder's side test agrees

    # no holes: every point of the wall band (outside the fluid, 0.5 dx ... n_dummy dx from the
    # wall, below the open top) has a particle within 0.8 dx (a perfect square layer gives
    # dx/sqrt(2) = 0.707 dx; measured 0.752 dx in the toe's 15 deg wedge), checked separately
    # near the toe and the crest so that a local hole is not averaged away
    lo = np.min(poly, axis=0) - R - DX
    hi = np.max(poly, axis=0) + R + DX
    g = np.mgrid[lo[0]:hi[0]:DX / 4, lo[1]:hi[1]:DX / 4].reshape(2, -1).T
    d = distance_to_polyline(g, poly)
    band = g[~inside_polygon(g, poly) & (d >= 0.5 * DX) & (d <= R) & (g[:, 1] <= H)]
    gap = nearest_distance(band, ps.x)
    assert gap.max() <= 0.8 * DX, band[np.argmax(gap)]
    for pos in [(X_TOE, 0.0), (x_top, y_top)]:
        near = np.hypot(*(band - np.array(pos)).T) < 2 * R
        assert near.sum() > 50 and gap[near].max() <= 0.8 * DX, pos


def v_shape(phi_deg, arm=0.3):
    """Two straight arms meeting at the origin with the fluid above and fluid angle phi: a
    valley for phi < 180, a ridge for phi > 180; listed left to right (fluid on the left)."""
    a = math.radians(phi_deg) if phi_deg < 180 else math.radians(360 - phi_deg)
    if phi_deg < 180:
        return [(arm * math.cos(math.pi / 2 + a / 2), arm * math.sin(math.pi / 2 + a / 2)),
                (0.0, 0.0),
                (arm * math.cos(math.pi / 2 - a / 2), arm * math.sin(math.pi / 2 - a / 2))]
    return [(-arm * math.sin(a / 2), -arm * math.cos(a / 2)), (0.0, 0.0),
            (arm * math.sin(a / 2), -arm * math.cos(a / 2))]


@pytest.mark.parametrize("phi", [30.0, 60.0, 135.0, 240.0, 270.0, 300.0])
def test_other_vertex_angles_filled_without_holes(phi):
    # Sharp valleys extend the corner lattice, ridges rely on overlapping strips; the same
    # spacing, side and hole criteria must hold at angles the beach does not have.
    poly = v_shape(phi)
    ps = polygon_walls(poly, DX, fluid_point=(0.0, 0.1) if phi < 180 else (0.0, 0.05))
    vv = np.array(poly)
    nseg = segment_normals(poly)
    dm = ps.kind == DUMMY
    assert nearest_distance(ps.x, ps.x, exclude_self=True).min() >= 0.5 * DX * (1 - 1e-9)
    assert polyline_signed_distance(ps.x[dm], vv, nseg).min() >= 0.5 * DX * (1 - 1e-9)
    R = N_DUMMY * DX
    g = np.mgrid[-0.2:0.2:DX / 4, -0.2:0.2:DX / 4].reshape(2, -1).T
    s = polyline_signed_distance(g, vv, nseg)
    band = g[(s >= 0.5 * DX) & (s <= R)]          # within 0.2 of the vertex: no open ends
    assert nearest_distance(band, ps.x).max() <= 0.8 * DX


@pytest.mark.parametrize("geometry", ["rectangle", "15deg_shelf", "15deg_wall", "valley30",
                                      "ridge270"])
def test_dummy_extrapolation_exact_for_linear_pressure(geometry):
    # p_d = p_w + offset_d . G_w (kernels/walls.dummy_values, G from the parent's face normals
    # and Neumann data) must give p(x_d) for a linear p at every dummy: plain dummies must lie
    # along their parent's normal, vertex dummies use the full gradient. Neumann data
    # n.grad p = (rho0/dt) n.(u* - U) with rho0 = dt = 1, U = 0 and u* = grad p everywhere.
    # Built through assemble_scene_particles after a fluid block, so parents are remapped.
    if geometry == "rectangle":
        poly = [(0.0, 0.5), (0.0, 0.0), (1.0, 0.0), (1.0, 0.5)]
    elif geometry == "valley30":
        poly = v_shape(30.0)
    elif geometry == "ridge270":
        poly = v_shape(270.0)
    else:
        poly = slope_tank(*SLOPE_TANKS[geometry])
    fluid, _ = fluid_block(0.2, 0.2, 3, 3, DX, 1000.0)
    ps = assemble_scene_particles([fluid, polygon_walls(poly, DX)])
    is_dummy = ps.kind == DUMMY
    assert np.allclose(ps.x[is_dummy] - ps.x[ps.parent[is_dummy]], ps.offset[is_dummy],
                       atol=1e-12)
    assert np.all(ps.kind[ps.parent[is_dummy]] == WALL)
    p0, grad = 2.5, np.array([0.37, -9.81e3])
    p = p0 + ps.x @ grad
    ustar = np.tile(grad, (len(ps), 1))
    out = np.zeros(len(ps))
    dummy_values(is_dummy, ps.parent, ps.offset, ps.face_normals, ustar, np.zeros((len(ps), 2)),
                 1.0, 1.0, out)
    p_d = p[ps.parent[is_dummy]] + out[is_dummy]
    assert np.allclose(p_d, p[is_dummy], rtol=0, atol=1e-12 * np.abs(p).max())


@pytest.mark.parametrize("args,kwargs,message", [
    # each message must name the offending value so the case author can find it
    (([(0.0, 0.0)], DX), {}, r"at least 2 vertices, got 1"),
    (([(0.0, 1.0), (0.0, 0.0), (0.0, 0.0), (1.0, 0.0)], DX), {},
     r"vertex 1 \(0\.0, 0\.0\) to vertex 2 \(0\.0, 0\.0\) has zero length"),
    (([(0.0, 1.0), (0.0, 0.0), (0.005, 0.0), (1.0, 0.0)], DX), {}, r"0\.005 m long, shorter"),
    (([(0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)], DX), {},
     r"self-intersecting.*segment 0 \(0\.0, 0\.0\)-\(1\.0, 1\.0\) meets segment 2"),
    (([(0.0, 0.0), (1.0, 0.0), (0.5, 0.0)], DX), {}, r"self-intersecting.*fold back.*vertex 1"),
    (([(0.0, 1.0), (0.0, 0.0), (1.0, 0.0), (0.0, 0.0)], DX), {}, r"self-intersecting"),
    (([(0.0, 1.0), (0.0, 0.0), (1.0, 0.0)], 0.0), {}, r"dx = 0\.0"),
    (([(0.0, 1.0), (0.0, 0.0), (1.0, 0.0)], -0.1), {}, r"dx = -0\.1"),
    (([(0.0, 1.0), (0.0, 0.0), (1.0, 0.0)], float("nan")), {}, r"dx = nan"),
    (([(0.0, 1.0), (0.0, 0.0), (1.0, 0.0)], DX), {"n_dummy": -1}, r"n_dummy = -1"),
    (([(0.0, 1.0), (0.0, 0.0), (1.0, 0.0)], DX), {"fluid_side": "up"}, r"fluid_side = 'up'"),
    (([(0.0, 1.0), (0.0, 0.0), (1.0, 0.0)], DX), {"fluid_point": (0.5, -0.2)},
     r"fluid_point \(0\.5, -0\.2\)"),
    (([(0.0, 1.0), (0.0, 0.0), (1.0, 0.0)], DX),
     {"fluid_side": "right", "fluid_point": (0.5, 0.5)}, r"fluid_point \(0\.5, 0\.5\)"),
    (([(1.0, 0.03), (0.0, 0.0), (1.0, 0.0)], DX), {},          # a 1.7 deg wedge
     r"wall particles at \(0\.02, 0\.0\) and \(0\.02\d*, 0\.0005\d*\) are closer than dx/2"),
])
def test_bad_input_raises(args, kwargs, message):
    with pytest.raises(ValueError, match=message):
        polygon_walls(*args, **kwargs)


def test_fluid_point_on_fluid_side_accepted():
    # the validation must not reject the correct orientation in either listing direction, and
    # the two listings give the same wall row (the dummies kept where candidates collide may
    # differ: the deletion order follows the listing)
    poly = slope_tank(*SLOPE_TANKS["15deg_shelf"])
    a = polygon_walls(poly, DX, fluid_point=FLUID_POINT)
    b = polygon_walls(poly[::-1], DX, fluid_side="right", fluid_point=FLUID_POINT)
    assert np.allclose(np.array(describe(a)[0]), np.array(describe(b)[0]), rtol=0, atol=1e-12)
