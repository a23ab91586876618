"""Kinematic contact simulator: contacts slide on an analytic surface along a law's velocities.

Each step evaluates the law, moves every contact by v dt and projects it back onto the surface
(closest point), then recomputes normals (and shape operators when the law needs curvature:
"oracle curvature"). Runs a batch of independent starts at once (positions (B, k, 3)).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from controllers._linalg import Array
from controllers.contacts import Contacts
from controllers.laws import LAWS
from controllers.residuals import eps_f, eps_m
from controllers.surfaces.base import Surface

#: Default step: dt = DT_GAIN / (k · the surface's largest principal curvature).
DT_GAIN = 1.0
#: Convergence threshold on ε_f and on ε_m (m divided by the characteristic length).
TOL = 1e-6


@dataclass
class Trajectory:
    """A simulated run. Leading axis: time step 0..T; then the batch shape; then (k, 3).

    ``eps_m`` uses m divided by ``length_scale``. ``speed`` (T, ...) is max_i |v_i| of the
    velocity applied at each step. ``converged_step`` (batch shape) is the first step from
    which ε_f < tol and ε_m < tol hold until the end of the run, −1 if they fail at the end.
    """

    positions: Array
    normals: Array
    eps_f: Array
    eps_m: Array
    speed: Array
    converged_step: Array
    dt: float
    tol: float
    length_scale: float

    @property
    def success(self) -> Array:
        """Converged at the end of the run (ε_f < tol and ε_m < tol)."""
        return self.converged_step >= 0

    @property
    def steps(self) -> int:
        """Number of steps simulated (T)."""
        return self.eps_f.shape[0] - 1

    def final_contacts(self) -> Contacts:
        """The contacts at the last step."""
        return Contacts._trusted(self.positions[-1], self.normals[-1])


def _converged_step(ok: Array) -> Array:
    """First index from which ``ok`` (T+1, ...) holds to the end; −1 if not at the end."""
    t = ok.shape[0]
    # index of the last False; converged from the next index on
    rev_false = np.flip(~ok, axis=0)
    any_false = rev_false.any(axis=0)
    last_false = t - 1 - np.argmax(rev_false, axis=0)
    step = np.where(any_false, last_false + 1, 0)
    return np.where(ok[-1], step, -1)


def simulate(
    surface: Surface,
    start_points: Array,
    law: str | Callable[..., Array],
    *,
    steps: int = 1000,
    dt: float | None = None,
    params: Mapping[str, float | bool] | None = None,
    oracle_curvature: bool | None = None,
    max_step: float | None = None,
    tol: float = TOL,
    stop_when_converged: bool = True,
) -> Trajectory:
    """Run ``law`` (a name in :data:`LAWS` or a callable) from ``start_points`` (..., k, 3).

    ``dt`` defaults to ``DT_GAIN / (k · surface.max_curvature)``: explicit Euler on the force
    law linearises to f ← (I − dt Σ_i S_i P_i) f, stable while dt · k · κ_max < 2, so this
    keeps a factor-2 margin (k = 2: 0.18 on the default ellipsoid, 0.13 on the p = 4 rounded
    box, 0.25 on the capsule; k = 3: two thirds of those).
    ``max_step`` (in units of the characteristic length) caps the displacement of the fastest
    contact per step: when max_i |v_i| dt exceeds it, the whole set's step is scaled down
    uniformly (directions unchanged), as a robot's bounded contact speed would.
    ``oracle_curvature`` hands the law the surface's true shape operators (default: only for
    "null_space"). Start points are projected onto the surface first. With
    ``stop_when_converged`` the run stops early once every start meets the tolerance.
    """
    fn = LAWS[law] if isinstance(law, str) else law
    if oracle_curvature is None:
        oracle_curvature = law == "null_space"
    params = dict(params or {})
    length = surface.characteristic_length
    x = surface.project(np.asarray(start_points, dtype=np.float64))
    if dt is None:
        dt = DT_GAIN / (x.shape[-2] * surface.max_curvature)
    pos = [x]
    c = surface.contacts(x, oracle_curvature)
    nor = [c.normals]
    ef = [eps_f(c)]
    em = [eps_m(c, length)]
    spd = []
    for _ in range(steps):
        v = fn(c, **params)
        vmax = np.linalg.norm(v, axis=-1).max(axis=-1)
        spd.append(vmax)
        h = dt
        if max_step is not None:
            cap = max_step * length
            h = np.where(vmax * dt > cap, cap / np.maximum(vmax, 1e-300), dt)[..., None, None]
        x = surface.project(x + h * v)
        c = surface.contacts(x, oracle_curvature)
        pos.append(x)
        nor.append(c.normals)
        ef.append(eps_f(c))
        em.append(eps_m(c, length))
        if stop_when_converged and np.all((ef[-1] < tol) & (em[-1] < tol)):
            break
    ef_a, em_a = np.array(ef), np.array(em)
    return Trajectory(
        positions=np.array(pos),
        normals=np.array(nor),
        eps_f=ef_a,
        eps_m=em_a,
        speed=np.array(spd),
        converged_step=_converged_step((ef_a < tol) & (em_a < tol)),
        dt=dt,
        tol=tol,
        length_scale=length,
    )


def random_starts(surface: Surface, k: int, n: int, seed: int) -> Array:
    """``n`` random starts of ``k`` contacts (n, k, 3) from ``numpy.random.default_rng(seed)``."""
    return surface.sample(np.random.default_rng(seed), (n, k))
