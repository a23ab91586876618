"""Cone frustum with rounded rims (a paper cup, a flower pot), and the cylinder as its special case.

The solid is a frustum z ∈ [−H/2, H/2], radius ``bottom_radius`` a at z = −H/2 and
``top_radius`` b at z = H/2, its two rims rounded with ``edge_radius`` e: the set of points
within e of an inner frustum K shrunk by e (flat caps at z = ±H/2 and the conical side stay
where the sharp frustum has them). Its wall is β = arctan((b − a)/H) off vertical. Rounding
makes the surface C¹ (not C²: the curvature jumps at the seams, as on the capsule) and gives
every point one normal, which a kinematic simulation over the rim needs.

Everything reduces to the meridian half-plane (ρ, z), ρ = |(x, y)|: the closest point of the
solid to a point lies in its meridian plane, and the closest point on the surface is the
closest point q of the inner trapezoid K pushed out by e, q + e (p − q)/|p − q| (p outside K),
or p + (δ + e) u for p inside K at depth δ below its nearest face of outward normal u.
Shape operator (dn = S dr) of the surface of revolution: S = κ_m t tᵀ + (n_ρ/ρ) e_φ e_φᵀ, with
t the meridian tangent, κ_m = 1/e on the rims and 0 on the caps and the side, n_ρ the
normal's radial component and e_φ the azimuthal unit vector: on the side the principal
curvatures are 0 (along the generator) and cos β / ρ (around).

On the side no two normals are opposite when β > 0: every side normal has the same downward
component −sin β, so f = Σ n_i ≠ 0 there (eq. 1); the frictionless laws leave the side.
"""

from __future__ import annotations

import numpy as np

from controllers._linalg import Array
from controllers.surfaces.base import Surface

_BISECTIONS = 60


class Frustum(Surface):
    """Rounded cone frustum; the defaults are a paper cup in metres: 6 cm across at the bottom,
    9 cm at the top, 11 cm tall (walls 7.8° off vertical), rims rounded with 2 mm."""

    name = "frustum"

    def __init__(
        self,
        bottom_radius: float = 0.03,
        top_radius: float = 0.045,
        height: float = 0.11,
        edge_radius: float = 0.002,
    ) -> None:
        a, b, h, e = map(float, (bottom_radius, top_radius, height, edge_radius))
        if min(a, b, h, e) <= 0:
            raise ValueError(f"need positive radii, height and edge radius; got {a}, {b}, {h}, {e}")
        if 2 * e >= h:
            raise ValueError(f"edge_radius {e} must be below half the height {h}")
        self.bottom_radius, self.top_radius, self.height, self.edge_radius = a, b, h, e
        length = np.hypot(b - a, h)
        #: The side's outward normal in the meridian plane (n_ρ, n_z) = (cos β, −sin β).
        self.side_normal = np.array([h / length, -(b - a) / length])
        self.wall_angle = float(np.arctan2(b - a, h))
        # inner trapezoid K: caps at z = ±(H/2 − e), side line n_s · (ρ, z) = c_s
        self._zb, self._zt = -h / 2 + e, h / 2 - e
        self._cs = float(self.side_normal @ np.array([a, -h / 2])) - e
        rb, rt = self._inner_radius(self._zb), self._inner_radius(self._zt)
        if min(rb, rt) <= 0:
            raise ValueError(f"edge_radius {e} too large for radii {a}, {b}")
        self._vb = np.array([rb, self._zb])
        self._vt = np.array([rt, self._zt])

    def _inner_radius(self, z: float) -> float:
        ns = self.side_normal
        return float((self._cs - ns[1] * z) / ns[0])

    @property
    def characteristic_length(self) -> float:
        return max(self.height / 2, self.bottom_radius, self.top_radius)

    @property
    def max_curvature(self) -> float:
        # the rims (1/e); around, n_ρ/ρ <= 1/(ρ_K + e) < 1/e
        return 1.0 / self.edge_radius

    # -- the meridian plane -----------------------------------------------------------------

    @staticmethod
    def _meridian(points: Array) -> tuple[Array, Array, Array]:
        """(ρ, z, ρ̂): radial distance, height and the radial unit vector (x on the axis)."""
        p = np.asarray(points, dtype=np.float64)
        rho = np.hypot(p[..., 0], p[..., 1])
        safe = np.where(rho > 0, rho, 1.0)
        ux = np.where(rho > 0, p[..., 0] / safe, 1.0)
        uy = np.where(rho > 0, p[..., 1] / safe, 0.0)
        return rho, p[..., 2], np.stack((ux, uy, np.zeros_like(ux)), axis=-1)

    def _closest_inner(self, q: Array) -> tuple[Array, Array, Array]:
        """Closest point of K to meridian points q (..., 2) with ρ >= 0, and the index of the
        nearest part: 0 bottom cap, 1 side, 2 top cap, 3 bottom rim vertex, 4 top rim vertex.
        Also whether q is inside K."""
        segments = (
            (np.array([0.0, self._zb]), self._vb),
            (self._vb, self._vt),
            (self._vt, np.array([0.0, self._zt])),
        )
        best = np.full(q.shape[:-1], np.inf)
        point = np.zeros_like(q)
        part = np.zeros(q.shape[:-1], dtype=np.int64)
        for i, (p0, p1) in enumerate(segments):
            d = p1 - p0
            s = np.clip(((q - p0) @ d) / (d @ d), 0.0, 1.0)
            c = p0 + s[..., None] * d
            dist = np.linalg.norm(q - c, axis=-1)
            which = np.full(part.shape, i)
            if i == 1:  # the side's ends are the rim vertices
                which = np.where(s <= 0.0, 3, np.where(s >= 1.0, 4, 1))
            elif i == 0:
                which = np.where(s >= 1.0, 3, 0)
            else:
                which = np.where(s <= 0.0, 4, 2)
            closer = dist < best
            best = np.where(closer, dist, best)
            point = np.where(closer[..., None], c, point)
            part = np.where(closer, which, part)
        inside = (q[..., 1] >= self._zb) & (q[..., 1] <= self._zt)
        inside &= q @ self.side_normal <= self._cs
        return point, part, inside

    def _surface_meridian(self, q: Array) -> tuple[Array, Array, Array]:
        """Closest surface point (meridian), its meridian normal and part index."""
        c, part, inside = self._closest_inner(q)
        d = q - c
        dist = np.linalg.norm(d, axis=-1)
        out = ~inside & (dist > 0)
        unit_out = d / np.where(out, dist, 1.0)[..., None]
        # inside K: the nearest face (depths below bottom, side, top)
        depths = np.stack(
            (q[..., 1] - self._zb, self._cs - q @ self.side_normal, self._zt - q[..., 1]), axis=-1
        )
        face = np.argmin(depths, axis=-1)
        normals = np.array([[0.0, -1.0], self.side_normal, [0.0, 1.0]])
        u_in = normals[face]
        depth = np.take_along_axis(depths, face[..., None], axis=-1)
        e = self.edge_radius
        surf = np.where(out[..., None], c + e * unit_out, q + (np.maximum(depth, 0.0) + e) * u_in)
        normal = np.where(out[..., None], unit_out, u_in)
        part = np.where(out, part, face)
        return surf, normal, part

    def _lift(self, m: Array, radial: Array) -> Array:
        return m[..., :1] * radial + m[..., 1:2] * np.array([0.0, 0.0, 1.0])

    # -- the Surface interface --------------------------------------------------------------

    def project(self, points: Array) -> Array:
        rho, z, radial = self._meridian(points)
        surf, _, _ = self._surface_meridian(np.stack((rho, z), axis=-1))
        return self._lift(surf, radial)

    def normal(self, points: Array) -> Array:
        rho, z, radial = self._meridian(points)
        _, normal, _ = self._surface_meridian(np.stack((rho, z), axis=-1))
        return self._lift(normal, radial)

    def part(self, points: Array) -> Array:
        """Which part a surface point lies on: 0 bottom cap, 1 side, 2 top cap, 3 bottom rim,
        4 top rim (the rounded edges)."""
        rho, z, _ = self._meridian(points)
        return self._surface_meridian(np.stack((rho, z), axis=-1))[2]

    def on_side(self, points: Array) -> Array:
        """Whether surface points lie on the conical side (not on a cap or a rounded rim)."""
        return self.part(points) == 1

    def shape_operator(self, points: Array) -> Array:
        rho, z, radial = self._meridian(points)
        surf, normal, part = self._surface_meridian(np.stack((rho, z), axis=-1))
        tangent = self._lift(np.stack((-normal[..., 1], normal[..., 0]), axis=-1), radial)
        kappa_m = np.where(part >= 3, 1.0 / self.edge_radius, 0.0)
        r_surf = surf[..., 0]
        kappa_phi = np.where(r_surf > 0, normal[..., 0] / np.where(r_surf > 0, r_surf, 1.0), 0.0)
        phi = np.stack((-radial[..., 1], radial[..., 0], np.zeros_like(rho)), axis=-1)
        s = kappa_m[..., None, None] * tangent[..., :, None] * tangent[..., None, :]
        s = s + kappa_phi[..., None, None] * phi[..., :, None] * phi[..., None, :]
        return s

    def _signed_distance(self, points: Array) -> Array:
        rho, z, _ = self._meridian(points)
        q = np.stack((rho, z), axis=-1)
        c, _, inside = self._closest_inner(q)
        dist = np.linalg.norm(q - c, axis=-1)
        depths = np.stack(
            (q[..., 1] - self._zb, self._cs - q @ self.side_normal, self._zt - q[..., 1]), axis=-1
        )
        return np.where(inside, -depths.min(axis=-1), dist) - self.edge_radius

    def radial(self, directions: Array) -> Array:
        d = np.asarray(directions, dtype=np.float64)
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        lo = np.zeros(d.shape[:-1])
        hi = np.full(
            d.shape[:-1], np.hypot(self.height / 2, max(self.bottom_radius, self.top_radius))
        )
        for _ in range(_BISECTIONS):
            mid = 0.5 * (lo + hi)
            outside = self._signed_distance(mid[..., None] * d) > 0
            hi = np.where(outside, mid, hi)
            lo = np.where(outside, lo, mid)
        return self.project(hi[..., None] * d)

    def sample_side(
        self, rng: np.random.Generator, shape: tuple[int, ...], margin: float = 0.1
    ) -> Array:
        """Random points on the conical side (*shape, 3): uniform azimuth, height uniform over
        the side's straight part less ``margin`` of its length at each end."""
        e = self.edge_radius
        lo = self._vb + e * self.side_normal
        hi = self._vt + e * self.side_normal
        s = rng.uniform(margin, 1.0 - margin, shape)
        m = lo + s[..., None] * (hi - lo)
        phi = rng.uniform(0.0, 2 * np.pi, shape)
        return np.stack((m[..., 0] * np.cos(phi), m[..., 0] * np.sin(phi), m[..., 1]), axis=-1)

    def side_point(self, height: float, azimuth: float) -> Array:
        """The side's point at ``height`` z (within the straight part) and ``azimuth`` (rad)."""
        ns = self.side_normal
        rho = (self._cs + self.edge_radius - ns[1] * height) / ns[0]
        return np.array([rho * np.cos(azimuth), rho * np.sin(azimuth), height])


class Cylinder(Frustum):
    """Rounded cylinder: a frustum with equal radii (walls vertical, opposite side normals)."""

    name = "cylinder"

    def __init__(
        self, radius: float = 0.035, height: float = 0.11, edge_radius: float = 0.002
    ) -> None:
        super().__init__(radius, radius, height, edge_radius)
