"""Intrinsic contact sensing on the spherical fingertips: contact point and object normal from the
six-axis load cell reading and the fingertip's known geometry.

Method: A. Bicchi, J. K. Salisbury and D. L. Brock, "Contact sensing from force measurements",
Int. J. Robotics Research 12(3), 1993 (intrinsic contact sensing). A soft-finger contact transmits
a force ``f`` through the contact point ``p`` on the fingertip surface and a pure torsional moment
``τ_n`` about the surface normal there; the load cell measures the resulting wrench about its own
origin. For a fingertip pad that is a sphere of radius ``R`` centred on the cell's site ``c``,
``p = c + R s`` with ``s`` the pad's outward unit normal, and the measured moment about ``c`` is

    τ = R s × f + τ_n s.                                                        (soft finger)

Three equations, three unknowns (``s`` on the unit sphere and ``τ_n``). Bicchi et al. solve the
general surface numerically; for the sphere the solution is closed form. With ``F = |f|``,
``u = f / F``, ``a = s·u`` and ``s = a u + s⊥``:

- along ``u``: ``τ·u = τ_n a``;
- across ``u``: ``τ⊥ = R F (s⊥ × u) + τ_n s⊥``, a scaled rotation of ``s⊥`` in the plane normal
  to ``u``, so ``|τ⊥|² = (R²F² + τ_n²)(1 − a²)``.

Eliminating ``τ_n = (τ·u)/a`` gives a quadratic in ``x = a²``,

    R²F² x² + (|τ|² − R²F²) x − (τ·u)² = 0,

with exactly one root in [0, 1] (the polynomial is ``−(τ·u)² ≤ 0`` at 0 and ``|τ⊥|² ≥ 0`` at 1).
The object pushes on the fingertip, so ``f·s < 0`` and ``a = −√x``; then ``τ_n = (τ·u)/a`` and,
inverting the scaled rotation,

    s⊥ = (τ_n τ⊥ + R f × τ) / (τ_n² + R²F²).

With ``τ_n = 0`` this is the classic line-of-action construction (the line of ``f`` intersected
with the sphere, on the side the force pushes into). No iteration is needed: a few dozen float
operations per finger, compiled (:mod:`graspsim.compiled`; the numpy form of the same solution
is the tests' reference, ``tests/test_compiled_kernels.py``).

The object's OUTWARD normal at the contact is ``−s`` (docs/design.md convention), the pressing
force is ``N = −f·s = −a F ≥ 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from graspsim.compiled import fma, kernel
from graspsim.load_cell_noise import LoadCellNoise
from graspsim.load_cells import FingertipLoadCells, raw_readings
from graspsim.robot_index import RobotIndex

#: Default force magnitude (N) above which a fingertip counts as in contact.
DEFAULT_CONTACT_THRESHOLD = 0.1
#: Guards of the divisions (N, N²·m², and s·u) far below any physical reading: a zero or
#: inconsistent reading gives finite numbers (and is inactive), a real one is unchanged to 1e-9.
_FORCE_EPS = 1e-15
_MOMENT2_EPS = 1e-30
_A_EPS = 1e-9


@dataclass
class SensedContacts:
    """What the fingertip cells tell about the contacts, one row per finger (FINGERS order).

    Attributes:
        positions: ``(3, 3)`` world contact points on the pad surfaces.
        normals: ``(3, 3)`` unit OUTWARD normals of the object at the contacts (world), i.e. minus
            the pad's outward normal at the contact point.
        normal_force: ``(3,)`` pressing force ``N = −f·s`` (N), ``≥ 0``; ``|f|`` when inactive.
        force_world: ``(3, 3)`` force the object applies to each fingertip (world).
        torsion: ``(3,)`` torsional moment (N·m) the object applies about the pad's outward normal.
        active: ``(3,)`` whether ``|f|`` exceeds the threshold. For inactive fingers the point and
            normal are those of a frictionless contact along the measured force (``s = −f/|f|``),
            or the pad's tip (site +z) if the force is exactly zero, and ``torsion`` is 0.
    """

    positions: np.ndarray
    normals: np.ndarray
    normal_force: np.ndarray
    force_world: np.ndarray
    torsion: np.ndarray
    active: np.ndarray


def sense_contacts(
    wrench_site: np.ndarray,
    site_pos: np.ndarray,
    site_rot: np.ndarray,
    radius: float,
    threshold: float = DEFAULT_CONTACT_THRESHOLD,
) -> SensedContacts:
    """Intrinsic contact sensing (Bicchi, Salisbury & Brock 1993) on spherical fingertips.

    Args:
        wrench_site: ``(k, 6)`` [force, moment] the environment applies to each fingertip, in the
            site frame, the moment about the site (the sphere's centre), as given by
            :meth:`graspsim.load_cells.FingertipLoadCells.contact_wrench`.
        site_pos: ``(k, 3)`` world positions of the sites (sphere centres).
        site_rot: ``(k, 3, 3)`` world-from-site rotations.
        radius: pad sphere radius ``R`` (m).
        threshold: force magnitude (N) above which a finger counts as in contact.

    Returns:
        The sensed contacts; see :class:`SensedContacts` and the module docstring for the solution
        (computed by the compiled :func:`_sense`; its numpy reference is in the tests).
    """
    k = len(site_pos)
    wrench = np.ascontiguousarray(wrench_site, dtype=float).reshape(k, 6)
    return SensedContacts(
        *_sense(
            wrench,
            np.ascontiguousarray(site_pos, dtype=float),
            np.ascontiguousarray(site_rot, dtype=float).reshape(k, 9),
            np.arange(k),
            float(radius),
            float(threshold),
        )
    )


@kernel
def _sense(
    wrench: np.ndarray,
    site_xpos: np.ndarray,
    site_xmat: np.ndarray,
    sites: np.ndarray,
    r: float,
    threshold: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The module docstring's solution, finger by finger in floats: ``wrench`` ``(k, 6)`` in the
    site frames, the sites' world positions and row-major rotations ``site_xpos[sites[i]]``,
    ``site_xmat[sites[i]]`` (MuJoCo's arrays as they are); returns :class:`SensedContacts`'
    fields in order."""
    k = len(sites)
    positions = np.empty((k, 3))
    normals = np.empty((k, 3))
    normal_force = np.empty(k)
    force_world = np.empty((k, 3))
    torsion = np.empty(k)
    active = np.empty(k, dtype=np.bool_)
    for i in range(k):
        rot = site_xmat[sites[i]]
        w = wrench[i]
        # The solution is frame-invariant: world frame from the start, f and τ rotated. The
        # products of 3-vectors are summed as numpy's matmul of these small matrices does on
        # the pinned OpenBLAS kernels (graspsim.compiled.fma), so the records keep their bits.
        f0 = fma(rot[2], w[2], fma(rot[1], w[1], rot[0] * w[0]))
        f1 = fma(rot[5], w[2], fma(rot[4], w[1], rot[3] * w[0]))
        f2 = fma(rot[8], w[2], fma(rot[7], w[1], rot[6] * w[0]))
        t0 = fma(rot[2], w[5], fma(rot[1], w[4], rot[0] * w[3]))
        t1 = fma(rot[5], w[5], fma(rot[4], w[4], rot[3] * w[3]))
        t2 = fma(rot[8], w[5], fma(rot[7], w[4], rot[6] * w[3]))
        ff = fma(f2, f2, fma(f1, f1, f0 * f0))
        tf = fma(f2, t2, fma(f1, t1, f0 * t0))
        tt = fma(t2, t2, fma(t1, t1, t0 * t0))
        force = math.sqrt(ff)
        touching = force > threshold
        inv_force = 1.0 / (force + _FORCE_EPS)
        tf_u = tf * inv_force  # τ·u
        big_a = r * r * ff + _MOMENT2_EPS  # R²F² (kept > 0)
        big_b = tt - big_a  # |τ|² − R²F²
        # Positive root of A x² + B x − C = 0 with C = (τ·u)², so √(B² + 4AC) = hypot(B, 2R τ·f).
        # B = τ_n² − R²N² < 0 wherever the torsion is below R times the pressing force
        # (torsional friction is far smaller), so this form has no cancellation where contacts
        # live; it loses digits only for B > 0 and x tiny, a force nearly tangent to the pad.
        x = (math.hypot(big_b, (2.0 * r) * tf) - big_b) / (2.0 * big_a)
        a = -math.sqrt(x)  # s·u < 0: the object pushes the pad (x ≤ 1 up to round-off)
        tau_n = tf_u / (a - _A_EPS)
        den = 1.0 / (tau_n * tau_n + big_a)
        # s = a u + g (τ − (τ·u) u) + h f × τ, g = τ_n / (τ_n² + R²F²), h = R / (τ_n² + R²F²).
        g = tau_n * den
        c = (a - g * tf_u) * inv_force
        h = r * den
        s0 = c * f0 + g * t0 + h * (f1 * t2 - f2 * t1)
        s1 = c * f1 + g * t1 + h * (f2 * t0 - f0 * t2)
        s2 = c * f2 + g * t2 + h * (f0 * t1 - f1 * t0)
        pressing = -a * force
        if not touching:
            # Inactive: a frictionless contact along the force, or the pad tip without any force.
            if ff == 0.0:
                s0, s1, s2 = rot[2], rot[5], rot[8]
            else:
                s0, s1, s2 = -f0 * inv_force, -f1 * inv_force, -f2 * inv_force
            tau_n = 0.0
            pressing = force
        centre = site_xpos[sites[i]]
        positions[i, 0] = centre[0] + r * s0
        positions[i, 1] = centre[1] + r * s1
        positions[i, 2] = centre[2] + r * s2
        normals[i, 0] = -s0
        normals[i, 1] = -s1
        normals[i, 2] = -s2
        normal_force[i] = pressing
        force_world[i, 0] = f0
        force_world[i, 1] = f1
        force_world[i, 2] = f2
        torsion[i] = tau_n
        active[i] = touching
    return positions, normals, normal_force, force_world, torsion, active


class ContactSensor:
    """The robot's contact sense: the three fingertip cells, their noise, intrinsic sensing.

    ``tare(data)`` out of contact (as the paper does before each trial), then ``read(data)`` every
    control tick: raw cell readings, corrupted by ``noise`` if given, tared and weight-compensated
    by :class:`graspsim.load_cells.FingertipLoadCells`, then :func:`sense_contacts`.

    Args:
        model: the compiled model (scene or robot alone).
        robot: its name maps.
        noise: a :class:`LoadCellNoise`, or None for ideal cells.
        threshold: force (N) above which a finger counts as in contact.
        radius: pad radius (m); by default the model's fingertip sphere radius.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        robot: RobotIndex,
        noise: LoadCellNoise | None = None,
        threshold: float = DEFAULT_CONTACT_THRESHOLD,
        radius: float | None = None,
    ) -> None:
        self.robot = robot
        self.cells = FingertipLoadCells(model, robot)
        self.noise = noise
        self.threshold = float(threshold)
        self.radius = float(model.geom_size[robot.tip_geoms[0], 0]) if radius is None else radius

    def raw(self, data: mujoco.MjData) -> np.ndarray:
        """``(3, 6)`` raw readings as the cells report them (noise and bias included)."""
        raw = raw_readings(data, self.robot)
        return raw if self.noise is None else self.noise.corrupt(raw)

    def tare(self, data: mujoco.MjData, samples: int = 10) -> None:
        """Zero the cells now (no contact assumed), averaging ``samples`` readings.

        The readings are drawn at this one instant, i.e. the hand is assumed still during the
        tare, as when the real cells are averaged before a trial.

        Same arithmetic as :meth:`FingertipLoadCells.tare`, but on the readings the cells report
        (with their bias and noise), so the tare removes the bias as on the real robot.
        """
        raw = self.raw(data)
        for _ in range(samples - 1):
            raw = raw + self.raw(data)
        self.cells.tare(data, raw=raw / samples)

    def contact_wrench(self, data: mujoco.MjData) -> np.ndarray:
        """``(3, 6)`` tared, weight-compensated, noisy contact wrench of each tip (site frame)."""
        return self.cells.contact_wrench(data, raw=self.raw(data))

    def read_for_record(self, data: mujoco.MjData) -> SensedContacts:
        """The contacts as the cells sense them now, without drawing a reading's noise: for
        the record's queries, which must not change the noise the controller then sees (the
        cells' constant offset is kept, the per-read noise left out)."""
        raw = raw_readings(data, self.robot)
        if self.noise is not None and self.noise.enabled:
            raw = raw + self.noise.bias
        return self._sense(data, self.cells.contact_wrench(data, raw=raw))

    def read(self, data: mujoco.MjData) -> SensedContacts:
        """Sense the contacts of every fingertip now."""
        return self._sense(data, self.contact_wrench(data))

    def _sense(self, data: mujoco.MjData, wrench: np.ndarray) -> SensedContacts:
        return SensedContacts(
            *_sense(
                wrench,
                data.site_xpos,
                data.site_xmat,
                self.robot.tip_sites,
                self.radius,
                self.threshold,
            )
        )
