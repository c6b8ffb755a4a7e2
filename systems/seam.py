"""Geometry of one tape seam on the MLI patch, in the world frame W.

Not a LeafSystem: a small value type shared by the contact plant, the controller, the
operator and the scene loader. Per-tick code calls `coords` and `point`, so they use plain
floats (numpy on 3-vectors costs more than the maths here; see ../shared/docs/drake-style.md).

Frames: the seam frame S has its origin at the seam start on the MLI top surface,
+x along the seam (start -> end, the cutting direction), +z the outward surface normal,
+y = z × x. The blade-tip frame T of the cutter is commanded to align with S while cutting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

Vec3 = tuple[float, float, float]


def _unit(v: Vec3, what: str) -> Vec3:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if not n > 1e-12:
        raise ValueError(f"{what} has zero length")
    return (v[0] / n, v[1] / n, v[2] / n)


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@dataclass(frozen=True)
class Seam:
    """A straight tape seam: start and end on the MLI top surface, and the surface normal.

    Attributes:
        name: the seam's name in the scene (e.g. "left", "top", "right").
        p_WStart: start point, world frame (m).
        p_WEnd: end point, world frame (m).
        n_W: outward unit normal of the MLI surface, world frame (orthogonalised against the
            seam direction on construction).
        tape_width: width of the tape (m); the blade is "in the seam" within ±width/2.
    """

    name: str
    p_WStart: Vec3
    p_WEnd: Vec3
    n_W: Vec3
    tape_width: float = 0.025
    # Derived, filled in __post_init__.
    u_W: Vec3 = field(init=False)  # unit cutting direction
    w_W: Vec3 = field(init=False)  # unit lateral direction, n × u
    length: float = field(init=False)  # m

    def __post_init__(self) -> None:
        s = tuple(float(x) for x in self.p_WStart)
        e = tuple(float(x) for x in self.p_WEnd)
        object.__setattr__(self, "p_WStart", s)
        object.__setattr__(self, "p_WEnd", e)
        d = (e[0] - s[0], e[1] - s[1], e[2] - s[2])
        length = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        u = _unit(d, f"seam '{self.name}' direction")
        n = _unit(tuple(float(x) for x in self.n_W), f"seam '{self.name}' normal")
        # Remove any component of n along u so that (u, w, n) is orthonormal.
        k = n[0] * u[0] + n[1] * u[1] + n[2] * u[2]
        n = _unit((n[0] - k * u[0], n[1] - k * u[1], n[2] - k * u[2]), f"seam '{self.name}' normal")
        object.__setattr__(self, "u_W", u)
        object.__setattr__(self, "n_W", n)
        object.__setattr__(self, "w_W", _cross(n, u))
        object.__setattr__(self, "length", length)

    def coords(self, p_W: Vec3) -> Vec3:
        """Seam coordinates (s, y, z) of a world point: s along the seam from its start (m),
        y lateral offset (m), z height above the MLI surface (m, negative = below)."""
        dx = p_W[0] - self.p_WStart[0]
        dy = p_W[1] - self.p_WStart[1]
        dz = p_W[2] - self.p_WStart[2]
        u, w, n = self.u_W, self.w_W, self.n_W
        return (
            dx * u[0] + dy * u[1] + dz * u[2],
            dx * w[0] + dy * w[1] + dz * w[2],
            dx * n[0] + dy * n[1] + dz * n[2],
        )

    def point(self, s: float, y: float = 0.0, z: float = 0.0) -> Vec3:
        """World point at seam coordinates (s, y, z) (m); the inverse of `coords`."""
        u, w, n, o = self.u_W, self.w_W, self.n_W, self.p_WStart
        return (
            o[0] + s * u[0] + y * w[0] + z * n[0],
            o[1] + s * u[1] + y * w[1] + z * n[1],
            o[2] + s * u[2] + y * w[2] + z * n[2],
        )

    def to_seam(self, v_W: Vec3) -> Vec3:
        """Components of a world-frame vector along (u, w, n): expressed in the seam frame S."""
        u, w, n = self.u_W, self.w_W, self.n_W
        return (
            v_W[0] * u[0] + v_W[1] * u[1] + v_W[2] * u[2],
            v_W[0] * w[0] + v_W[1] * w[1] + v_W[2] * w[2],
            v_W[0] * n[0] + v_W[1] * n[1] + v_W[2] * n[2],
        )

    def to_world(self, v_S: Vec3) -> Vec3:
        """World-frame vector from its seam-frame components (inverse of `to_seam`)."""
        u, w, n = self.u_W, self.w_W, self.n_W
        return (
            v_S[0] * u[0] + v_S[1] * w[0] + v_S[2] * n[0],
            v_S[0] * u[1] + v_S[1] * w[1] + v_S[2] * n[1],
            v_S[0] * u[2] + v_S[1] * w[2] + v_S[2] * n[2],
        )

    def R_WS(self) -> tuple[Vec3, Vec3, Vec3]:
        """Rotation matrix of the seam frame in W as three rows (row-major 3×3)."""
        u, w, n = self.u_W, self.w_W, self.n_W
        return ((u[0], w[0], n[0]), (u[1], w[1], n[1]), (u[2], w[2], n[2]))
