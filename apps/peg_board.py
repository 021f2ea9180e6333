"""The peg-in-hole task board, built from primitives for a given hole.

MuJoCo collides a mesh as its convex hull, so a hole cannot be a mesh. Here it is a ring of
``segments`` boxes whose inner faces are the sides of a regular polygon: the polygon's
*inscribed* circle is the hole's radius, so the clearance a round peg sees is never smaller than
the nominal one (and larger toward the polygon's corners by at most
:math:`R(1/\\cos(\\pi/n) - 1)`, 0.01 mm for a 16.5 mm hole with 64 sides). The ring fills a
square around the hole, and four plates fill the rest of the board around the square, all with
their tops at ``surface_height``, so the board is flat everywhere but in the hole. A plate closes
the hole's bottom (a blind hole ``depth`` deep). The board sits on a table.

Contact (measured with the TX90 and the 16 and 12 mm pegs, 1 ms physics step, see
tests/test_app_peg_in_hole.py): the board collides with the peg through explicit ``<pair>``
elements (its geoms have no contype), which set per pair

* ``solref`` 5 ms, ``solimp`` 0.99-0.999: at 5 N the peg sinks < 1 µm into the surface while
  still, ≤ 5 µm while sliding; the deepest penetration, ≤ 40 µm, is the transient impact of the
  peg on the far wall as it falls into the hole at search speed. A stiffer solref (2-3 ms)
  lowers that impact but makes the sliding contact force jitter more than ±1 N;
* elliptic friction cones with μ = 0.3 (steel on aluminium) and a soft frictional reference,
  ``solreffriction`` 1 s: MuJoCo's convex contact model otherwise trades normal force for
  friction while sliding and makes a pressed tool hop (a 15 kg point mass sliding at 15 mm/s
  under 5 N: normal force ±12 N with the default, ±0 with this). Sliding friction is still
  μ N; the price is a slow creep (≈ 1 mm/s) under a tangential push below μ N;
* ``ccd_tolerance`` 1e-10 (200 iterations): at the default 1e-6 the convex collision of the
  peg's flat face with a box edge occasionally returns a 0.7 mm penetration along the side.

Example::

    xml = peg_board_xml(hole_diameter=0.0165, hole_position=(0.645, 0.052))
    description = wbcf.Description("tx90", tool="peg", scene=xml)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from wbcf.apps.cell import FLOOR_ASSETS, ROOM
from wbcf.errors import ConfigurationError

#: Contact parameters of the board (MJCF attribute values); see the module docstring.
CONTACT = {
    "solref": "0.005 1",
    "solimp": "0.99 0.999 0.0001 0.5 2",
    "solreffriction": "1 1",
    "friction": "0.3 0.005 0.0001",  # sliding, torsional, rolling
}

#: Nominal hole position (world x, y) [m] and board top height [m]: under the peg tip of the
#: TX90 at q = [0, 0.5, 1.5, 0, π − 2, 0] (tip at (0.640, 0.050, 0.494)), 4 mm below it.
NOMINAL_HOLE_XY = (0.640, 0.050)
SURFACE_HEIGHT = 0.490


def _fmt(*values: float) -> str:
    return " ".join(f"{v:.7g}" for v in values)


def _box(name: str, center: Sequence[float], half: Sequence[float], yaw: float = 0.0) -> str:
    """One board box: centre (x, y, z) [m], half sizes [m], rotation about z [rad]."""
    # a quaternion (w, x, y, z): no dependence on the compiler's angle unit
    orientation = f' quat="{_fmt(math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))}"' if yaw else ""
    return (
        f'      <geom name="{name}" class="board" type="box" pos="{_fmt(*center)}" '
        f'size="{_fmt(*half)}"{orientation}/>'
    )


def peg_board_xml(
    hole_diameter: float = 0.0165,
    hole_position: npt.ArrayLike = NOMINAL_HOLE_XY,
    surface_height: float = SURFACE_HEIGHT,
    *,
    depth: float = 0.030,
    segments: int = 64,
    board_center: npt.ArrayLike | None = None,
    board_half_size: float = 0.06,
    board_thickness: float = 0.040,
    peg_geom: str | None = "tool/peg_geom",
) -> str:
    """MJCF scene of a task board with one round, chamfer-free, blind hole.

    Args:
        hole_diameter: diameter of the hole (inscribed circle of the polygon) [m].
        hole_position: (x, y) of the hole axis in the world frame [m].
        surface_height: z of the board's top surface in the world frame [m].
        depth: depth of the hole, from the surface to the bottom plate [m].
        segments: number of boxes (polygon sides) of the hole's wall.
        board_center: (x, y) of the board's centre in the world frame [m]; default the
            nominal hole position, so that a hole offset moves the hole inside the board.
        board_half_size: half side of the square board [m].
        board_thickness: thickness of the board [m] (≥ depth + 5 mm for the bottom plate).
        peg_geom: name of the peg's geom in the composed plant (the shipped pegs attached
            with the prefix "tool/"), to pair with every board geom. None: no pairs, the
            board collides with anything, with the same solref, solimp and friction but
            pyramidal cones and no solreffriction (e.g. to inspect the geometry alone).

    Returns:
        The scene's MJCF text: floor, table, board, a light, camera "overview", and site
        "hole" at the centre of the hole's mouth (z up) — the ground truth, for evaluation.

    Raises:
        ConfigurationError: a parameter out of range, or a hole that does not fit the board.
    """
    R = hole_diameter / 2
    if not (0.001 <= R <= 0.05):
        raise ConfigurationError(f"hole_diameter must be in [2, 100] mm, got {hole_diameter} m")
    if int(segments) != segments or segments < 16:
        raise ConfigurationError(f"segments must be an integer ≥ 16, got {segments}")
    if not depth > 0 or board_thickness < depth + 0.005:
        raise ConfigurationError(
            f"need depth > 0 and board_thickness ≥ depth + 5 mm, got depth={depth} m, "
            f"board_thickness={board_thickness} m"
        )
    hx, hy = (float(v) for v in np.asarray(hole_position, dtype=np.float64)[:2])
    if board_center is None:
        cx, cy = hx, hy
    else:
        cx, cy = (float(v) for v in np.asarray(board_center, dtype=np.float64)[:2])
    top = float(surface_height)
    n = int(segments)
    # square around the hole that the ring fills: half side a, its corners inside the ring
    a = R / math.cos(math.pi / n) + 0.001
    length = a * math.sqrt(2) - R + 0.001  # radial length of a wall box
    half_width = (R + length) * math.tan(math.pi / n)  # boxes overlap: no gap at the outside
    B = board_half_size
    if abs(hx - cx) + a > B or abs(hy - cy) + a > B:
        raise ConfigurationError(
            f"the hole at ({hx}, {hy}) does not fit the board centred at ({cx}, {cy}) with "
            f"half size {B} m"
        )
    half_height = depth / 2
    z_wall = top - half_height
    geoms = []
    for i in range(n):
        phi = 2 * math.pi * i / n
        r = R + length / 2
        geoms.append(
            _box(
                f"hole_wall_{i:02d}",
                (hx + r * math.cos(phi), hy + r * math.sin(phi), z_wall),
                (length / 2, half_width, half_height),
                phi,
            )
        )
    bottom = top - board_thickness
    geoms.append(
        _box(
            "hole_bottom",
            (hx, hy, (bottom + top - depth) / 2),
            (a, a, (board_thickness - depth) / 2),
        )
    )
    zc, hz = top - board_thickness / 2, board_thickness / 2
    x0, x1, y0, y1 = cx - B, cx + B, cy - B, cy + B
    plates = {
        "board_xmin": (x0, hx - a, y0, y1),
        "board_xmax": (hx + a, x1, y0, y1),
        "board_ymin": (hx - a, hx + a, y0, hy - a),
        "board_ymax": (hx - a, hx + a, hy + a, y1),
    }
    for name, (xa, xb, ya, yb) in plates.items():
        geoms.append(
            _box(name, ((xa + xb) / 2, (ya + yb) / 2, zc), ((xb - xa) / 2, (yb - ya) / 2, hz))
        )
    cone = "pyramidal" if peg_geom is None else "elliptic"
    table_half = bottom / 2
    names = [g.split('"')[1] for g in geoms]
    solref, solimp, friction = CONTACT["solref"], CONTACT["solimp"], CONTACT["friction"]
    if peg_geom is None:
        contact = f'priority="1" solref="{solref}" solimp="{solimp}" friction="{friction}"'
        pairs = ""
    else:
        contact = 'contype="0" conaffinity="0"'
        slide, spin, roll = friction.split()
        lines = "\n".join(
            f'    <pair geom1="{name}" geom2="{peg_geom}" condim="3" '
            f'friction="{slide} {slide} {spin} {roll} {roll}" solref="{solref}" '
            f'solimp="{solimp}" solreffriction="{CONTACT["solreffriction"]}"/>'
            for name in names
        )
        pairs = f"  <contact>\n{lines}\n  </contact>"
    return f"""<mujoco model="peg_board">
  <!-- generated by wbcf.apps.peg_board: hole {hole_diameter * 1e3:.4g} mm at
       ({hx:.5f}, {hy:.5f}), surface z = {top:.4f} m, {n} wall boxes -->
  <option cone="{cone}" ccd_iterations="200" ccd_tolerance="1e-10"/>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default>
    <default class="board">
      <geom {contact} rgba="0.75 0.77 0.8 1"/>
    </default>
  </default>
  <asset>
{FLOOR_ASSETS}
  </asset>
  <worldbody>
{ROOM}
    <geom name="table" type="box" pos="{_fmt(cx, cy, table_half)}"
          size="{_fmt(0.25, 0.3, table_half)}" rgba="0.62 0.45 0.30 1"/>
{chr(10).join(geoms)}
    <site name="hole" pos="{_fmt(hx, hy, top)}" size="0.001" group="4"/>
    <camera name="overview" pos="{_fmt(cx + 0.35, cy - 0.35, top + 0.25)}"
            xyaxes="0.707 0.707 0 -0.35 0.35 0.87"/>
    <camera name="closeup" pos="{_fmt(cx + 0.12, cy - 0.12, top + 0.08)}"
            xyaxes="0.707 0.707 0 -0.3 0.3 0.9"/>
  </worldbody>
{pairs}
</mujoco>
"""


__all__ = ["CONTACT", "NOMINAL_HOLE_XY", "SURFACE_HEIGHT", "peg_board_xml"]
