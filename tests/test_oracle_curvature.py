"""The oracle shape operators agree with finite differences of the objects' surface normals."""

from __future__ import annotations

import numpy as np
import pytest

from graspsim.oracle_curvature import oracle_shape_operators
from graspsim.scene import SceneConfig, build_scene


def _object_distance(scene, point):
    """Signed distance of the object (union of its geoms) and its numerical outward normal."""
    from graspsim.oracle_curvature import _local_geometry

    def distance(x):
        values = []
        for geom in scene.object_geoms:
            rotation = scene.data.geom_xmat[geom].reshape(3, 3)
            local = rotation.T @ (x - scene.data.geom_xpos[geom])
            values.append(_local_geometry(scene.model, geom, local)[0])
        return min(values)

    h = 1e-6
    grad = np.array(
        [(distance(point + h * e) - distance(point - h * e)) / (2 * h) for e in np.eye(3)]
    )
    return distance(point), grad / np.linalg.norm(grad)


def _project(scene, point):
    for _ in range(20):
        d, n = _object_distance(scene, point)
        point = point - d * n
    return point, _object_distance(scene, point)[1]


@pytest.mark.parametrize(
    ("name", "local_point"),
    [
        ("towel_roll", (0.05, 0.0, 0.0)),  # side
        ("towel_roll", (0.0, 0.02, 0.1)),  # top face
        ("towel_roll", (0.046, 0.0, 0.097)),  # rounded rim
        ("squirt_bottle", (0.0, 0.035, -0.05)),  # cylindrical body
        ("squirt_bottle", (0.025, 0.0, 0.055)),  # ellipsoidal shoulder
        ("squirt_bottle", (0.0, 0.005, 0.11)),  # flat top of the cap (sharp-edged cylinder)
        ("detergent_bottle", (0.0, 0.04, -0.05)),  # flat face
        ("detergent_bottle", (0.068, 0.034, -0.05)),  # rounded corner
    ],
)
def test_shape_operator_matches_finite_differences(name, local_point):
    scene = build_scene(SceneConfig(object=name))
    centre = scene.data.xpos[scene.object_body]
    point, normal = _project(scene, centre + np.array(local_point))
    operator = oracle_shape_operators(scene, point[None], normal[None])[0]
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    first = np.cross(normal, helper)
    first /= np.linalg.norm(first)
    for tangent in (first, np.cross(normal, first)):
        step = 2e-4
        ahead, ahead_normal = _project(scene, point + step * tangent)
        behind, behind_normal = _project(scene, point - step * tangent)
        # dn = S dr along the surface (docs/design.md); central differences, error O(step² κ³).
        np.testing.assert_allclose(
            (ahead_normal - behind_normal) / (2 * step),
            operator @ (ahead - behind) / (2 * step),
            atol=0.2,
        )
    assert np.all(np.linalg.eigvalsh(operator) >= -1e-9), "convex objects: S is PSD"
