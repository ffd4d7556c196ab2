"""Lap joint: two crossing timber members with half-lap notches, 2 mm clearance, the moving member seated from above.

Geometry (task frame at the fixed member's bottom centre, z up): both members are ``WIDTH`` wide, ``THICKNESS``
thick and ``LENGTH`` long. The fixed member runs along x and has a notch in its top half, ``WIDTH + CLEARANCE``
wide along x; the moving member runs along y and has the mirror notch in its bottom half. Seated, the moving
member's top slab sits in the fixed member's notch (x is constrained with 2 mm clearance) and its notch straddles
the fixed member's bottom half (y is constrained with 2 mm clearance); both members are then flush. Every
collision shape is a box (exact box-box contacts in Bullet), never one convex hull of the notched member.

The moving member's legs reach half a thickness below its notch, so the first possible contact (a leg on the
fixed member's top when the y offset exceeds the clearance) is a full thickness (30 mm) above the goal; episodes
start 3 mm above that, 33 mm above the goal, and no start pose of any level touches the fixed member
(``tests/test_envs.py`` checks every corner of every level).
"""

from __future__ import annotations

import math

from rd2_envs.parts import FIXTURE_FRICTION, Box, GripperSpec, PartSpec
from rd2_envs.tasks.base import Level, SeatTolerance, Task

WIDTH = 0.06
THICKNESS = 0.03
LENGTH = 0.30
#: total clearance of each notch (the paper's 2 mm tolerance)
CLEARANCE = 0.002
#: the contact's Coulomb coefficient, the moving member's (the fixture's is 1: Bullet multiplies the two): smooth
#: timber, below dry timber's 0.25-0.5, which ``friction_scale`` 2-3 reaches (the ``friction-x2``/``-x3`` conditions)
FRICTION = 0.16


def _notched(axis: int, notch_on_top: bool, rgba: tuple[float, float, float, float], mass: float) -> PartSpec:
    """A member along ``axis`` (0 = x, 1 = y) as three boxes: a full-length half slab and two end blocks.

    Frame at the member's centre. ``notch_on_top``: the notch is cut from the top half (fixed member) or the
    bottom half (moving member).
    """
    h4 = THICKNESS / 4
    slab_z, block_z = (-h4, h4) if notch_on_top else (h4, -h4)
    inner = (WIDTH + CLEARANCE) / 2
    block_half_len = (LENGTH / 2 - inner) / 2
    block_centre = inner + block_half_len

    def along(length_half: float, centre: float, z: float) -> Box:
        half = [WIDTH / 2, WIDTH / 2, h4]
        pos = [0.0, 0.0, z]
        half[axis] = length_half
        pos[axis] = centre
        return Box((half[0], half[1], half[2]), (pos[0], pos[1], pos[2]))

    boxes = (
        along(LENGTH / 2, 0.0, slab_z),
        along(block_half_len, block_centre, block_z),
        along(block_half_len, -block_centre, block_z),
    )
    return PartSpec(boxes=boxes, mass=mass, rgba=rgba, lateral_friction=FRICTION)


def _fixed_member() -> PartSpec:
    member = _notched(0, notch_on_top=True, rgba=(0.76, 0.6, 0.42, 1.0), mass=0.0)
    # task frame at the member's bottom face: shift the boxes up by half the thickness
    boxes = tuple(Box(b.half_extents, (b.pos[0], b.pos[1], b.pos[2] + THICKNESS / 2)) for b in member.boxes)
    return PartSpec(boxes=boxes, mass=0.0, rgba=member.rgba, lateral_friction=FIXTURE_FRICTION)


def _gripper() -> GripperSpec:
    """The authors' custom gripper, about 4.3 kg: a palm and two fingers clamping the member's x faces.

    The fingers grip the member 60 mm either side of its centre, over the legs, so they never reach the fixed
    member (which is only 30 mm wide either side of the crossing); the palm stays 20 mm above the member, so it
    clears the fixed member when seated.
    """
    palm_half_height = 0.03
    palm_bottom = -2 * palm_half_height
    gap = 0.02
    finger = (0.005, 0.01, (gap + 0.024) / 2)  # reaches 24 mm down the member's sides
    fingers = tuple(
        Box(finger, (sx * (WIDTH / 2 + finger[0]), sy * 0.06, palm_bottom - finger[2])) for sx in (-1, 1) for sy in (-1, 1)
    )
    palm = Box((0.06, 0.09, palm_half_height), (0.0, 0.0, -palm_half_height))
    part = PartSpec(boxes=(palm, *fingers), mass=4.3, com=(0.0, 0.0, -palm_half_height), rgba=(0.3, 0.35, 0.4, 1.0))
    return GripperSpec(part=part, piece_pos=(0.0, 0.0, palm_bottom - gap - THICKNESS / 2))


class LapJoint(Task):
    """Half-lap cross joint of two timber members, 2 mm clearance; see the module docstring for the geometry."""

    name = "lap_joint"
    id_name = "LapJoint"
    label = "lap-joint"
    title = "Lap joint"
    #: the legs touch the fixed member on the side the member must move to along y
    cop_sign = (-1.0, 1.0)
    gripper = _gripper()
    #: the moving member: 0.42 kg (the paper's member; 60 x 30 x 300 mm of 780 kg/m^3 oak)
    piece = _notched(1, notch_on_top=False, rgba=(0.85, 0.7, 0.5, 1.0), mass=0.42)
    fixture = _fixed_member()
    goal_position = (0.0, 0.0, THICKNESS / 2)
    #: the legs start 3 mm above the fixed member's top, where the first contact of a start off in y happens
    approach_height = THICKNESS + 0.003
    #: legs 1 mm down the fixed member's sides: an aligned member has entered the fit
    entry_height = THICKNESS - 0.001
    #: seated: within 0.5 mm of the seat, laterally within the 1 mm half clearance (+0.2 mm contact
    #: penetration), square within 1 degree
    seat = SeatTolerance(depth=5e-4, lateral=1.2e-3, angle=math.radians(1.0))
    eps = 0.05
    friction = FRICTION
    #: L1: within the clearance (straight down assembles it: the open-loop level); L2+: both x and y off by more
    #: than the clearance, on random sides, so the member lands on the fixed member's edge and must search; from
    #: L3 on the yaw is beyond what the 2 mm clearance admits over the 60 mm crossing (about 1.9 deg)
    levels = {
        1: Level.mm_deg((0.0, 0.6), 0.5, (0.0, 0.5)),
        2: Level.mm_deg((2.0, 4.0), 0.5, (0.0, 1.0)),
        3: Level.mm_deg((3.0, 6.0), 1.0, (2.0, 3.0)),
        4: Level.mm_deg((4.0, 8.0), 1.0, (2.5, 5.0)),
        5: Level.mm_deg((6.0, 12.0), 1.5, (3.0, 8.0)),
    }
