"""The shapes of the assembly parts: boxes and convex hulls, rigid parts, grippers, and static bodies from them.

The vocabulary that tasks describe their fixtures, grippers and pieces in (:mod:`rd2_envs.tasks`) and that
:mod:`rd2_envs.tool` builds the held tool from. No mount code: the tasks import this module, not the tool.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from rd2_envs.spatial import FloatArray, quat_to_matrix


@dataclass(frozen=True)
class Box:
    """A box collision/visual shape: half extents (m) and its pose in the owning part's frame."""

    half_extents: tuple[float, float, float]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Hull:
    """A convex hull of ``vertices`` (m, in the piece frame); becomes its own massless link of the tool.

    ``triangles`` (vertex indices, outward winding) are only needed for the visual shape; without them the hull
    is invisible.
    """

    vertices: tuple[tuple[float, float, float], ...]
    triangles: tuple[int, ...] = ()


def square_loft(rings: tuple[tuple[float, float], ...], inset: float = 0.0) -> Hull:
    """A convex solid through square cross-sections ``(half_width, z)`` (m, bottom to top), e.g. a chamfered peg.

    :param rings: at least two ``(half_width, z)`` pairs, ``z`` increasing; the outline must be convex.
    :param inset: shrink the vertices by this collision margin (m) so that the hull plus PyBullet's margin has
        the nominal size: every face moves inwards by about ``inset`` (the rings' half widths and the end caps).
    """
    if len(rings) < 2 or any(z1 <= z0 for (_, z0), (_, z1) in itertools.pairwise(rings)):
        raise ValueError(f"rings must be at least two (half_width, z) pairs with increasing z, got {rings}")
    corners = ((1, 1), (-1, 1), (-1, -1), (1, -1))
    last = len(rings) - 1
    vertices = []
    for i, (half, z) in enumerate(rings):
        z_in = z + inset if i == 0 else z - inset if i == last else z
        vertices += [(sx * (half - inset), sy * (half - inset), z_in) for sx, sy in corners]
    faces = [(0, 2, 1), (0, 3, 2)]
    top = 4 * last
    faces += [(top, top + 1, top + 2), (top, top + 2, top + 3)]
    for ring in range(last):
        base = 4 * ring
        for i in range(4):
            j = (i + 1) % 4
            faces += [(base + i, base + j, base + j + 4), (base + i, base + j + 4, base + i + 4)]
    return Hull(tuple(vertices), tuple(k for face in faces for k in face))


#: a fixture's friction coefficient: Bullet's contact friction is the product of the two bodies' coefficients, so
#: with 1 on the fixture every contact with the piece has the piece's coefficient, the task's
FIXTURE_FRICTION = 1.0


@dataclass(frozen=True)
class PartSpec:
    """A rigid part: boxes (one compound shape), optional convex hulls, mass (kg), COM in the part frame, colour.

    A part without boxes is its first hull (the other hulls, if any, are extra links of the tool).
    Box-box contacts in Bullet are exact; hulls are padded by a collision margin (see :func:`square_loft`).
    """

    boxes: tuple[Box, ...]
    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hulls: tuple[Hull, ...] = ()
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)
    lateral_friction: float = 0.5


@dataclass(frozen=True)
class GripperSpec:
    """A gripper: its shape (frame at the sensing face, z up), and where it holds the piece centre.

    :param part: geometry and mass of the gripper, frame at the sensing face.
    :param piece_pos: position of the piece centre in the gripper frame (m), piece axes parallel to the gripper's.
    """

    part: PartSpec
    piece_pos: tuple[float, float, float]


def shape_ids(client: Any, part: PartSpec) -> tuple[int, int]:
    if not part.boxes:  # a part made of one convex hull
        hull = part.hulls[0]
        collision = client.createCollisionShape(client.GEOM_MESH, vertices=[list(v) for v in hull.vertices])
        return collision, hull_visual(client, hull, part.rgba)
    kwargs = {
        "shapeTypes": [client.GEOM_BOX] * len(part.boxes),
        "halfExtents": [list(b.half_extents) for b in part.boxes],
        "collisionFramePositions": [list(b.pos) for b in part.boxes],
        "collisionFrameOrientations": [list(b.quat) for b in part.boxes],
    }
    collision = client.createCollisionShapeArray(**kwargs)
    visual_kwargs = {k.replace("collision", "visual"): v for k, v in kwargs.items()}
    visual = client.createVisualShapeArray(**visual_kwargs, rgbaColors=[list(part.rgba)] * len(part.boxes))
    return collision, visual


def hull_visual(client: Any, hull: Hull, rgba: tuple[float, float, float, float]) -> int:
    if not hull.triangles:
        return -1
    vertices = [list(v) for v in hull.vertices]
    return client.createVisualShape(client.GEOM_MESH, vertices=vertices, indices=list(hull.triangles), rgbaColor=list(rgba))


def box_inertia(part: PartSpec) -> FloatArray:
    """Diagonal inertia (kg m^2) of a part, approximated by the bounding box of its shapes (COM at its centre)."""
    corners = [np.asarray(v) for hull in part.hulls for v in hull.vertices]
    for b in part.boxes:
        h = np.asarray(b.half_extents)
        R = quat_to_matrix(b.quat)
        for s in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
            corners.append(np.asarray(b.pos) + R @ (s * h))
    size = np.ptp(np.array(corners), axis=0)
    return part.mass / 12.0 * np.array([size[1] ** 2 + size[2] ** 2, size[0] ** 2 + size[2] ** 2, size[0] ** 2 + size[1] ** 2])


def make_static_body(client: Any, part: PartSpec, pos: FloatArray, quat: FloatArray) -> int:
    """A fixed (mass 0) body from a part's boxes at world pose ``(pos, quat)``; used for task fixtures."""
    collision, visual = shape_ids(client, part)
    body = client.createMultiBody(0.0, collision, visual, basePosition=list(pos), baseOrientation=list(quat))
    client.changeDynamics(body, -1, lateralFriction=part.lateral_friction)
    return body
