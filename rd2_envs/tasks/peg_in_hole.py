"""Peg in hole: a Panda-style parallel gripper holds a chamfered square peg; the hole has 0 mm nominal clearance.

Geometry (task frame at the hole's floor centre, z up): a 20 mm square peg, 60 mm long, with a 2 mm x 45 degree
chamfer at its tip; the hole is exactly 20 mm square (four box walls, 20 mm deep, on a floor plate), so only
the chamfer eases the entry. The goal is the peg resting on the floor.

Contact engineering that makes a 0 mm fit insert in PyBullet 3.2.7 without jamming, tunnelling or exploding
(``tests/test_envs_physics.py`` checks each point):

- The peg is one convex hull (its chamfered outline) and the walls are boxes. Bullet pads convex hulls by a
  collision margin (measured: contact points lie 1 mm outside the hull's faces) but treats box-box contacts
  exactly. The hull is therefore inset by ``HULL_MARGIN`` so that hull + margin is the nominal 20.0 mm peg,
  and the margin's rounding of the chamfer-to-side edge gives a smooth transition: a boxed peg body on a hull
  tip leaves a step there on which the sharp wall edge catches.
- The drive (the mount) is compliant sideways and in tilt, so the chamfer can centre the peg.
"""

from __future__ import annotations

import math

from rd2_envs.parts import FIXTURE_FRICTION, Box, GripperSpec, PartSpec, square_loft
from rd2_envs.tasks.base import Level, SeatTolerance, Task

PEG_HALF = 0.01
PEG_HALF_LENGTH = 0.03
CHAMFER = 0.002
HOLE_DEPTH = 0.02
#: hole walls extend this far from the centre (m): room for the peg to land on the surface at every level
WALL_HALF = 0.05
#: PyBullet's collision margin around convex hulls (measured in PyBullet 3.2.7)
HULL_MARGIN = 0.001
#: the contact's Coulomb coefficient, the peg's (the hole's is 1: Bullet multiplies the two): lubricated steel
#: (0.05-0.15); ``friction_scale`` 3 (the ``friction-x3`` condition) gives 0.27, towards dry steel's 0.3-0.5
FRICTION = 0.09


def _peg() -> PartSpec:
    rings = ((PEG_HALF - CHAMFER, -PEG_HALF_LENGTH), (PEG_HALF, -PEG_HALF_LENGTH + CHAMFER), (PEG_HALF, PEG_HALF_LENGTH))
    hull = square_loft(rings, inset=HULL_MARGIN)
    # steel, 20 x 20 x 60 mm: 0.19 kg
    return PartSpec(boxes=(), hulls=(hull,), mass=0.19, rgba=(0.75, 0.75, 0.8, 1.0), lateral_friction=FRICTION)


def _hole() -> PartSpec:
    h, W, z = PEG_HALF, WALL_HALF, HOLE_DEPTH / 2
    side = (W - h) / 2
    walls = (
        Box((W, side, z), (0.0, h + side, z)),
        Box((W, side, z), (0.0, -h - side, z)),
        Box((side, h, z), (h + side, 0.0, z)),
        Box((side, h, z), (-h - side, 0.0, z)),
        Box((W, W, 0.005), (0.0, 0.0, -0.005)),
    )
    return PartSpec(boxes=walls, mass=0.0, rgba=(0.45, 0.5, 0.55, 1.0), lateral_friction=FIXTURE_FRICTION)


def _panda_hand() -> GripperSpec:
    """Franka Panda hand (0.73 kg): palm 200 x 60 x 60 mm, two fingers clamping the peg's x faces near its top."""
    palm = Box((0.03, 0.1, 0.03), (0.0, 0.0, -0.03))
    finger_half = (0.005, 0.01, 0.0125)
    fingers = tuple(Box(finger_half, (sx * (PEG_HALF + finger_half[0]), 0.0, -0.06 - finger_half[2])) for sx in (-1, 1))
    part = PartSpec(boxes=(palm, *fingers), mass=0.73, com=(0.0, 0.0, -0.035), rgba=(0.9, 0.9, 0.9, 1.0))
    # the peg's top is flush with the palm, the fingers hold its top 25 mm (15 mm above the walls when inserted)
    return GripperSpec(part=part, piece_pos=(0.0, 0.0, -0.06 - PEG_HALF_LENGTH))


class PegInHole(Task):
    """Chamfered square peg into a 0 mm clearance square hole; see the module docstring."""

    name = "peg_in_hole"
    id_name = "PegInHole"
    label = "peg-in-hole"
    title = "Peg in hole"
    #: the peg touches the surface on the side away from the hole
    cop_sign = (-1.0, -1.0)
    gripper = _panda_hand()
    piece = _peg()
    fixture = _hole()
    goal_position = (0.0, 0.0, PEG_HALF_LENGTH)
    #: the tip starts 3 mm above the hole's top surface
    approach_height = HOLE_DEPTH + 0.003
    #: tip 1 mm below the surface: an aligned peg has entered the chamfer
    entry_height = HOLE_DEPTH - 0.001
    #: inserted to within 0.5 mm of the hole's floor; at 0 mm clearance an inserted peg is centred and square
    seat = SeatTolerance(depth=5e-4, lateral=5e-4, angle=math.radians(1.0))
    eps = 0.05
    friction = FRICTION
    #: L1: within the taper (pure downward motion inserts: the open-loop level); L2+: the tip lands on the surface
    #: beyond the taper's reach (about 3 mm: the 2 mm chamfer plus the hull margin's rounding), in any direction
    #: (a constant diagonal push reaches the directions within asin(3 mm / r) of its own: 12-17 % at L2)
    levels = {
        1: Level.mm_deg((0.0, 1.5), 0.3, (0.0, 1.0)),
        2: Level.mm_deg((6.0, 8.0), 0.5, (0.0, 2.0), radial=True),
        3: Level.mm_deg((7.0, 10.0), 1.0, (1.0, 3.0), radial=True),
        4: Level.mm_deg((8.0, 12.0), 1.5, (2.0, 4.0), radial=True),
        5: Level.mm_deg((9.0, 14.0), 2.0, (3.0, 5.0), radial=True),
    }
