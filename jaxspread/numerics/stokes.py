"""Boundary-integral Stokes solver for an axisymmetric viscous body (docs/numerics.md §3, option A).

Interior Stokes flow of viscosity µ in a body bounded by a closed contour S (n outward,
f = σ·n the traction of the inside fluid on its boundary) satisfies, for x0 on S,

    (1/8π) ∫_S [u(x) − u(x0)]·T(x, x0)·n dS  =  (1/µ)(1/8π) ∫_S G(x0, x)·f(x) dS.      (*)

The u(x0) subtraction is the rigid-body identity (∫ T·n dS = −8π I from inside): no free
term is needed, and corners (the contact line) are exact. The exterior problem with the
same kernels reads u(x0) = −(1/µ)(1/8π) ∫ G·f dS + (1/8π) ∫ [u − u(x0)]·T·n dS.

Discretization: nodal collocation; densities and geometry interpolated by the segments'
spectral bases; Gauss–Legendre quadrature on each element (between consecutive nodes); on
the one or two elements next to a collocation point the logarithmic part of every kernel
is subtracted and integrated with a log-weighted Gauss rule. The dense linear system is
solved by `jnp.linalg.solve`, so gradients use the implicit rule.

Solves provided:
- `solve_mixed`: cell on the substrate: traction given on the free surface (Eq 4), velocity
  (zero: no-slip, Eq 9) given on the contact disk; returns the free-surface velocity and the
  disk traction.
- `solve_traction`: closed drop with traction given (free drop; rigid z-translation fixed by
  zero mean axial velocity).
- `solve_velocity`: closed body with velocity given, interior or exterior (the traction is
  determined up to a multiple of n; its normal integral is prescribed).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import geometry as geo
from .kernels import log_moments, moments, ring_kernels, separation
from .quadrature import gauss_legendre, gauss_log
from .spectral import AxisBasis, PolesBasis


class _SegmentQuadrature:
    """Static quadrature data of one segment inside a `Boundary`.

    Each element (between consecutive nodes) is a Gauss–Legendre panel, except elements
    where the integrands are nearly singular, which are split into `near_split` panels:
    - the `near_elements` elements next to a contact line, where the two segments meet at
      the contact angle and Chebyshev-graded elements of one segment lie within one element
      length of the other's nodes;
    - the element next to an axis node, where the kernels of a target at distance r0 from
      the axis are singular at the target's mirror image (−r0, z0), one element away.
    """

    def __init__(self, seg: geo.Segment, node_points, axis_points, quad, quad_log,
                 near_elements=4, near_split=4):
        th = seg.basis.theta
        n = seg.n
        t, w = gauss_legendre(quad)
        tl, wl = gauss_log(quad_log)
        lo, hi = [], []  # panel end parameters
        end_panel = {}  # (element, end) -> panel index touching that node
        for e in range(n):
            near_contact = seg.basis.degenerate_end and e >= n - near_elements
            near_axis = e in seg.basis.axis_nodes or e + 1 in seg.basis.axis_nodes
            split = near_split if (near_contact or near_axis) else 1
            edges = th[e] + (th[e + 1] - th[e]) * np.arange(split + 1) / split
            end_panel[(e, 0)] = len(lo)
            end_panel[(e, 1)] = len(lo) + split - 1
            lo.extend(edges[:-1])
            hi.extend(edges[1:])
        lo, hi = np.array(lo), np.array(hi)
        dth = hi - lo
        pts = (lo[:, None] + t[None, :] * dth[:, None]).ravel()
        self.weights = (w[None, :] * np.abs(dth)[:, None]).ravel()
        self.mats = geo.PointMatrices(seg.basis, pts)
        # Log-singular pairs: a collocation point at an end of a panel (not on the axis).
        pair_point, pair_gauss, pair_logt, log_theta, log_w = [], [], [], [], []
        for e in range(n):
            for end in (0, 1):
                p = node_points[e + end]
                if p in axis_points:
                    continue
                k = end_panel[(e, end)]
                # |x − x0|² ∝ t² near a regular node, ∝ t⁴ at a degenerate end (dx/dθ = 0).
                power = 4.0 if (seg.basis.degenerate_end and e + end == n) else 2.0
                pair_point.append(p)
                pair_gauss.append(k * quad + np.arange(quad))
                pair_logt.append(power * np.log(t if end == 0 else 1.0 - t))
                start, other = (lo[k], hi[k]) if end == 0 else (hi[k], lo[k])
                log_theta.append(start + tl * (other - start))
                log_w.append(-power * wl * abs(dth[k]))
        self.pair_point = np.array(pair_point)
        self.pair_gauss = np.array(pair_gauss)
        self.pair_logt = np.array(pair_logt)
        self.log_weights = np.array(log_w)
        self.log_mats = geo.PointMatrices(seg.basis, np.concatenate(log_theta))
        self.quad_log = quad_log


class Boundary:
    """A closed contour made of segments, with its collocation points and quadrature.

    `node_points[s][j]` is the global collocation point of node j of segment s (segments
    share their end points); `axis_points` are the points on the symmetry axis, where only
    the axial equation and axial unknowns exist (u_r = f_r = 0 by symmetry).
    """

    def __init__(self, segments, node_points, axis_points, quad=6, quad_log=6):
        self.segments = list(segments)
        self.node_points = [np.asarray(p) for p in node_points]
        self.n_points = int(max(int(p.max()) for p in self.node_points) + 1)
        self.axis_points = tuple(sorted(axis_points))
        self.quad = [
            _SegmentQuadrature(seg, pts, self.axis_points, quad, quad_log)
            for seg, pts in zip(self.segments, self.node_points)
        ]
        P = self.n_points
        axis_r_rows = set(self.axis_points)
        self.rows = np.array([i for i in range(2 * P) if i not in axis_r_rows])

    def seg_cols(self, s):
        """Valid density columns (r values off the axis, all z values) of segment s."""
        seg = self.segments[s]
        n1 = seg.n + 1
        return np.concatenate([seg.off_axis, n1 + np.arange(n1)])

    def point_cols(self, points):
        """Columns of the global velocity vector [u_r(points); u_z(points)] for `points`."""
        points = np.asarray(points)
        off = np.array([p for p in points if p not in self.axis_points], dtype=int)
        return np.concatenate([off, self.n_points + points])


def _kernels(r0, z0, fr):
    """All ring kernels between targets (r0, z0) and sources `fr` (broadcast)."""
    a, big_a, m, m1 = separation(r0, z0, fr.r, fr.z)
    return ring_kernels(r0, z0, fr.r, fr.z, fr.nr, fr.nz, moments(m, m1), big_a), m1


def _log_kernels(r0, z0, fr):
    a, big_a, m, m1 = separation(r0, z0, fr.r, fr.z)
    return ring_kernels(r0, z0, fr.r, fr.z, fr.nr, fr.nz, log_moments(m1), big_a)


def _flatten(k):
    return k["M"] + k["Q"] + (k["R"][0],)


class Operators(eqx.Module):
    """Discrete boundary operators of one contour configuration.

    - `single[s]`: (2P, 2(n_s+1)) matrix of (1/8π)∫ G·f ds for nodal traction of segment s
      (rows [r-rows; z-rows] of the P collocation points, columns [f_r; f_z] of the nodes).
    - `double`: (2P, 2P) matrix of (1/8π)∫ [u − u(x0)]·T·n dS acting on the global
      velocity [u_r; u_z] at the collocation points (velocity is continuous across segments).
    - `rigid`: (3, P) double layers (1/8π)∫ T·n dS of the constant fields at each point:
      the (rr, rz = zr, zz) components, −1/2, 0, −1/2 at smooth points.
    """

    single: list
    double: jax.Array
    rigid: jax.Array


_ODD = (0, 2, 4, 6)  # M_rr, M_zr, Q_rr, Q_zr act on odd (radial) densities
_EVEN = (1, 3, 5, 7)  # M_rz, M_zz, Q_rz, Q_zz act on even (axial) densities


def operators(boundary: Boundary, positions) -> Operators:
    """Assemble the single- and double-layer operators for nodal `positions` [(r, z), ...].

    The kernels of every segment are evaluated in two calls (all target × Gauss-point pairs;
    all log-subtraction pairs), so the compiled program holds one copy of each kernel formula.
    """
    P = boundary.n_points
    r0 = jnp.zeros(P)
    z0 = jnp.zeros(P)
    for (r, z), pts in zip(positions, boundary.node_points):
        r0 = r0.at[pts].set(r)
        z0 = z0.at[pts].set(z)

    frames = [geo.frame(seg, q.mats, r, z) for (r, z), seg, q in zip(positions, boundary.segments, boundary.quad)]
    log_frames = [geo.frame(seg, q.log_mats, r, z) for (r, z), seg, q in zip(positions, boundary.segments, boundary.quad)]
    # Regular quadrature: every collocation point against every Gauss point of every segment.
    kern_all, _ = _kernels(r0[:, None], z0[:, None], _row(_concat(frames)))
    kern_all = jnp.stack(_flatten(kern_all))  # (9, P, Σ Q_s)
    # Log subtraction: the panels next to each collocation point (Gauss points, then the
    # log-weighted rule), flattened over pairs and segments.
    targets, sources = [], []
    for q, fr, frl in zip(boundary.quad, frames, log_frames):
        pp = q.pair_point
        targets += [np.repeat(pp, q.pair_gauss.shape[1]), np.repeat(pp, q.quad_log)]
        sources += [_take(fr, q.pair_gauss.ravel()), frl]
    targets = np.concatenate(targets)
    log_all = jnp.stack(_flatten(_log_kernels(r0[targets], z0[targets], _concat(sources))))  # (9, Σ pairs)

    single = []
    double = jnp.zeros((2 * P, 2 * P))
    rigid = jnp.zeros((3, P))  # ∫R_r, ∫Q_rz, ∫Q_zz over the whole contour, per point
    col, pos = 0, 0
    for seg, q, pts, fr, frl in zip(boundary.segments, boundary.quad, boundary.node_points, frames, log_frames):
        n1 = seg.n + 1
        pp, pg = q.pair_point, q.pair_gauss
        wj = q.weights * fr.jac
        kern = kern_all[:, :, col:col + wj.shape[0]] * wj[None, None, :]  # (9, P, Q)
        col += wj.shape[0]
        n_gauss, n_log = pg.size, len(pp) * q.quad_log
        klog = log_all[:, pos:pos + n_gauss].reshape(9, *pg.shape)
        kadd = log_all[:, pos + n_gauss:pos + n_gauss + n_log].reshape(9, len(pp), q.quad_log)
        pos += n_gauss + n_log
        # Log subtraction on the panels next to each collocation point ...
        kern = kern.at[:, pp[:, None], pg].add(klog * (-q.pair_logt * wj[pg])[None])
        # ... and the log-weighted Gauss integral of what was subtracted.
        kadd = kadd * (q.log_weights * frl.jac.reshape(len(pp), q.quad_log))[None]  # (9, pairs, Qlog)

        def blocks(comps, interp, log_interp):
            out = (kern[comps,].reshape(len(comps) * P, -1) @ interp).reshape(len(comps), P, n1)
            extra = jnp.einsum("ckl,klj->ckj", kadd[comps,], log_interp.reshape(len(pp), q.quad_log, n1))
            return out.at[:, pp].add(extra)

        odd = blocks(_ODD, q.mats.odd, q.log_mats.odd)
        even = blocks(_EVEN, q.mats.even, q.log_mats.even)
        single.append(jnp.block([[odd[0], even[0]], [odd[1], even[1]]]))
        cols = np.concatenate([pts, P + pts])
        double = double.at[:, cols].add(jnp.block([[odd[2], even[2]], [odd[3], even[3]]]))
        # Integrals of the constant fields for the rigid-body subtraction.
        const = kern[(8, 5, 7),].sum(axis=2).at[:, pp].add(kadd[(8, 5, 7),].sum(axis=2))
        rigid = rigid + const
    idx = jnp.arange(P)
    double = double.at[idx, idx].add(-rigid[0])
    double = double.at[idx, P + idx].add(-rigid[1])
    double = double.at[P + idx, idx].add(-rigid[1])
    double = double.at[P + idx, P + idx].add(-rigid[2])
    return Operators(single, double, rigid)


def _concat(frames):
    return geo.Frame(*(jnp.concatenate([getattr(f, k) for f in frames]) for k in _FIELDS))


def _take(frame, index):
    return geo.Frame(*(getattr(frame, k)[index] for k in _FIELDS))


_FIELDS = ("r", "z", "nr", "nz", "jac")


def _row(fr):
    return geo.Frame(*(getattr(fr, f)[None, :] for f in _FIELDS))


class DropBoundary(Boundary):
    """A closed free drop, pole to pole, with `n` elements on the meridian."""

    def __init__(self, n, quad=6, quad_log=6):
        seg = geo.Segment(PolesBasis(n), +1.0)
        super().__init__([seg], [np.arange(n + 1)], (0, n), quad, quad_log)


class SubstrateBoundary(Boundary):
    """A cell on the substrate: free surface (pole → contact line) plus the contact disk.

    Points 0…n are the free-surface nodes (n: the contact line); points n+1…n+m are the
    disk nodes from its centre outward (disk node m is the contact line, point n). `stretch`
    sets the node grading of both segments (`spectral.AxisBasis`).
    """

    def __init__(self, n_free, n_disk, quad=6, quad_log=6, stretch=0.0):
        free = geo.Segment(AxisBasis(n_free, stretch), -1.0)
        disk = geo.Segment(AxisBasis(n_disk, stretch), +1.0)
        disk_points = np.concatenate([n_free + 1 + np.arange(n_disk), [n_free]])
        super().__init__([free, disk], [np.arange(n_free + 1), disk_points], (0, n_free + 1), quad, quad_log)
        self.disk_grading = disk.basis.grading(disk.basis.theta)

    def disk_nodes(self, contact_radius):
        """Nodal (r, z) of the contact disk, graded toward the contact line."""
        r = contact_radius * jnp.asarray(self.disk_grading)
        return r.at[0].set(0.0), jnp.zeros_like(r)


def _stack(fr, fz):
    return jnp.concatenate([fr, fz])


def _split(v):
    n = v.shape[0] // 2
    return v[:n], v[n:]


class MixedSystem(eqx.Module):
    """The collocation system of a cell on the substrate at one shape (Eqs 2–4, 9), assembled once.

    A y = B f/µ, with unknowns y = [free-surface nodal velocity (all points but the contact line,
    radial components off the axis); disk traction × `scale`/µ] and f the free-surface nodal
    traction [f_r; f_z]. `solve` returns the velocity for a traction, optionally linearized about
    this shape (the semi-implicit step).
    """

    a: jax.Array  # (rows, unknowns)
    b: jax.Array  # (rows, 2(n+1)): single layer of the free surface
    double: jax.Array  # (rows, 2P): double layer, for a prescribed disk velocity
    scale: jax.Array
    boundary: SubstrateBoundary = eqx.field(static=True)

    @property
    def velocity_index(self):
        """For each velocity unknown, its index in the free-surface vector [r_0…r_n; z_0…z_n]."""
        n, P = self.boundary.segments[0].n, self.boundary.n_points
        cols = self.boundary.point_cols(np.arange(n))
        return np.where(cols < P, cols, cols - P + n + 1)

    def solve(self, traction, mu, disk_velocity=None, jacobian=None, dt=0.0):
        """Free-surface velocity and disk traction for a free-surface traction (see `solve_mixed`).

        With `jacobian` J (∂f/∂u of the traction with respect to the velocity unknowns, shape
        (2(n+1), len(velocity_index)): ∂f/∂x times the placement of the unknowns) the traction is
        taken at the shape displaced by `dt`·u: it solves A y = B (f + dt·J u)/µ, the linearly
        implicit Euler step whose velocity u damps the stiff capillary and adhesion modes.
        """
        boundary = self.boundary
        n, P = boundary.segments[0].n, boundary.n_points
        u_cols = boundary.point_cols(np.arange(n))
        f_cols = boundary.seg_cols(1)
        nu = len(u_cols)
        a = self.a
        if jacobian is not None:
            a = a.at[:, :nu].add(-(dt / mu) * (self.b @ jacobian))
        rhs = self.b @ _stack(*traction) / mu
        if disk_velocity is not None:
            disk_pts = boundary.node_points[1]
            u_known = jnp.zeros(2 * P)
            u_known = u_known.at[disk_pts].set(disk_velocity[0]).at[P + disk_pts].set(disk_velocity[1])
            rhs = rhs - self.double @ u_known
        x = jnp.linalg.solve(a, rhs)
        u = jnp.zeros(2 * P).at[u_cols].set(x[:nu])
        f = jnp.zeros(2 * (boundary.segments[1].n + 1)).at[f_cols].set(x[nu:] * mu / self.scale)
        ur, uz = u[: n + 1], u[P : P + n + 1]
        if disk_velocity is not None:
            ur, uz = ur.at[n].set(disk_velocity[0][-1]), uz.at[n].set(disk_velocity[1][-1])
        return (ur, uz), _split(f)


def mixed_system(boundary: SubstrateBoundary, r, z) -> MixedSystem:
    """Assemble the mixed system of a cell with free surface (r, z) (contact radius r[-1])."""
    n = boundary.segments[0].n
    rd, zd = boundary.disk_nodes(r[-1])
    ops = operators(boundary, [(r, z), (rd, zd)])
    scale = jnp.sqrt(jnp.sum(r * r) / r.shape[0])  # a length, for conditioning
    rows = boundary.rows
    u_cols = boundary.point_cols(np.arange(n))  # free points except the contact line
    f_cols = boundary.seg_cols(1)
    a = jnp.concatenate([ops.double[rows][:, u_cols], -ops.single[1][rows][:, f_cols] / scale], axis=1)
    return MixedSystem(a, ops.single[0][rows], ops.double[rows], scale, boundary)


def solve_mixed(boundary: SubstrateBoundary, r, z, traction, mu, disk_velocity=None):
    """Velocity of a cell on a no-slip substrate (Eqs 2–4, 9).

    **Arguments:**
    - `boundary`: a `SubstrateBoundary`.
    - `r, z`: free-surface nodes (pole first; the last node is the contact line on z = 0,
      so the contact radius is `r[-1]`).
    - `traction`: (f_r, f_z) nodal traction σ·n that the cell's interior fluid exerts on the
      free surface, i.e. the sum of the external stresses of Eq 4 (length units consistent
      with `mu`: with µm, s and Pa the velocity comes out in µm/s).
    - `mu`: viscosity.
    - `disk_velocity`: optional (u_r, u_z) on the disk nodes (default: no slip).

    **Returns:** `(u, f_disk)`: free-surface nodal velocity (u_r, u_z) (zero at the contact
    line) and the traction (f_r, f_z) on the disk nodes (centre first).
    """
    return mixed_system(boundary, r, z).solve(traction, mu, disk_velocity)


def _surface_weights(boundary: Boundary, r, z):
    """Nodal weights w_j with ∫ g dS ≈ Σ w_j g_j for even-parity nodal data g."""
    seg, q = boundary.segments[0], boundary.quad[0]
    fr = geo.frame(seg, q.mats, r, z)
    return (2 * jnp.pi * fr.r * fr.jac * q.weights) @ q.mats.even


def solve_traction(boundary: DropBoundary, r, z, traction, mu):
    """Velocity of a closed drop with given surface traction (f_r, f_z) = σ·n (interior).

    The rigid axial translation left free by a traction condition is removed by requiring
    ∫ u_z dS = 0 (bordered system).
    """
    P = boundary.n_points
    ops = operators(boundary, [(r, z)])
    rows = boundary.rows
    cols = boundary.point_cols(np.arange(P))
    a = ops.double[rows][:, cols]
    b = ops.single[0][rows] @ _stack(*traction) / mu
    w = _surface_weights(boundary, r, z)
    c = jnp.zeros(2 * P).at[P:].set(w)[cols]
    v = jnp.zeros(2 * P).at[P:].set(1.0)[rows]
    big = jnp.block([[a, v[:, None]], [c[None, :], jnp.zeros((1, 1))]])
    x = jnp.linalg.solve(big, jnp.concatenate([b, jnp.zeros(1)]))
    u = jnp.zeros(2 * P).at[cols].set(x[:-1])
    return _split(u)


def solve_velocity(boundary: DropBoundary, r, z, velocity, mu, exterior=False, normal_force=0.0):
    """Traction σ·n on a closed body with given surface velocity (u_r, u_z).

    Interior (default) or exterior flow; for the exterior problem the traction is the one
    the outside fluid exerts on the body (n points into the fluid). A traction ∝ n drives no
    flow, so ∫ f·n dS = `normal_force` is prescribed (bordered system).
    """
    P = boundary.n_points
    ops = operators(boundary, [(r, z)])
    rows = boundary.rows
    seg_cols = boundary.seg_cols(0)
    u = _stack(*velocity)
    rhs = ops.double @ u
    if exterior:
        rhs = u - rhs
    sign = -1.0 if exterior else 1.0
    a = sign * ops.single[0][rows][:, seg_cols] / mu
    nr, nz = geo.node_normals(boundary.segments[0], r, z)
    w = _surface_weights(boundary, r, z)
    c = _stack(w * nr, w * nz)[seg_cols]
    v = _stack(nr, nz)[rows]
    big = jnp.block([[a, v[:, None]], [c[None, :], jnp.zeros((1, 1))]])
    x = jnp.linalg.solve(big, jnp.concatenate([rhs[rows], jnp.asarray(normal_force)[None]]))
    f = jnp.zeros(2 * P).at[seg_cols].set(x[:-1])
    return _split(f)
