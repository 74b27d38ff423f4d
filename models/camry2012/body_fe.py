"""Representative FE model of the trimmed car body of the 2012 Toyota Camry (README.md here).

The original crash FE model is not available, so the body is a 3-D Euler-Bernoulli beam
space frame (``modeler.flex.fe_beam``) of the load paths of a unibody sedan - sills, front
rails, floor rails, rear rails, hinge/A/B/C pillars, roof rails and bows, floor cross members,
dash (firewall lower cross member, firewall stiffeners, cowl), front and rear strut towers,
radiator support, bumper beams, rear panel, front and rear suspension members - with thin-walled
steel box sections (:data:`SECTIONS`).  Everything that is not a beam (outer panels, closures,
glass, trim, seats, fuel, ...) is non-structural mass: lumped translational point masses at frame
nodes (:data:`NSM_ITEMS`) plus four calibration groups (:data:`CALIBRATION_GROUPS`) whose
masses are solved so that the total mass is exactly 1006.5 kg and the CoG exactly
(0, 0, 0.602) m.  The structural mass matrix is consistent.

Frame: the FE frame *is* the vehicle frame of the model (x forward, y left, z up, origin under
the car body CoG), units m, kg, N, s.  The 20 interface nodes sit exactly at the hard points of
vehicle_data.py; the strut domes are frame nodes at the top of the strut towers, the suspension-member
points are nodes of the two suspension members (modelled as part of the body, stiff), the engine
mounts and the torque rod end sit on short stiff brackets.

Not mirror-symmetric on purpose: the engine mounts and the torque rod end are where the data put
them and the battery and steering column sit on the left (driver) side; a front-right mass group
(washer reservoir, air box, fuse box) keeps the CoG on y = 0.  The small asymmetry also makes every eigenvector unique up to its
sign (no exactly mirrored entries of equal magnitude), which keeps the sign-fixed SID reproducible.

Section and mass values are documented estimates (see the tables below).  The calibrated
quantities are the cabin joint efficiency (:data:`CABIN_JOINT_EFFICIENCY`), the glass shear
thickness (:data:`PANEL_THICKNESS`) and the roof bow / header sections, so that the free-free
body has its first torsion mode at 26.4 Hz (target 22-30) and its first vertical bending at
31.2 Hz (target 25-35); :func:`classify_modes` identifies the mode shapes.

Use from a model file (models/camry2012/model.py): put this folder on ``sys.path`` (or load the
file with ``importlib``) and call :func:`interface_node_ids`, :func:`car_body_inertia`, or load
``data/car_body.sid.npz`` with ``modeler.flex.load_sid``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
from scipy import sparse

from modeler.flex.cms import lowest_modes, sid_from_fe
from modeler.flex.fe_beam import BeamElement, BeamSection, assemble
from modeler.flex.nodes import FEModel, NodeTable
from modeler.flex.sid import SID
from modeler.flex.sid_build import nodal_point_masses, rigid_mass_properties

HERE = Path(__file__).resolve().parent
DATA_DIR = HERE / "data"
FE_DIR = DATA_DIR / "fe"
SID_FILE = DATA_DIR / "car_body.sid.npz"

# --- given (README.md, "Vehicle data") ------------------------------------------------------
BODY_MASS = 1006.5                          # [kg] car body (flexible), given
BODY_COG = (0.0, 0.0, 0.602)                # [m] in the vehicle frame, given
DAMPING = 0.025                             # modal damping ratio (estimate: 2-3 % for a car body)
N_INNER = 28                                # inner (free normal) modes; + 12 boundary modes
SID_NAME = "car_body"

# Interface nodes: FE id, name, position [m] (the suspension and engine-mount hard points).
# Ids 1..20 are reserved for them; frame nodes start at FRAME_FIRST_ID.
_FRONT_LEFT = (("dome", (1.412, 0.594, 0.766)),           # strut top (dome)
               ("lower_rod1", (1.684, 0.400, 0.237)),     # lower rod 1 inner (front bushing)
               ("lower_rod2", (1.370, 0.428, 0.171)),     # lower rod 2 inner (rear bushing)
               ("tie_rod", (1.213, 0.255, 0.247)))        # tie rod inner (rack end)
_REAR_LEFT = (("dome", (-1.397, 0.600, 0.839)),           # strut top (dome)
              ("lateral_link1", (-1.307, 0.175, 0.219)),  # lateral link 1 inner
              ("lateral_link2", (-1.487, 0.200, 0.229)),  # lateral link 2 inner
              ("strut_rod", (-0.897, 0.640, 0.289)))      # strut rod body end
_ENGINE = (("engine_mount_right", (1.60, -0.42, 0.62)),
           ("engine_mount_left", (1.55, 0.45, 0.58)),
           ("engine_mount_rear", (1.30, 0.00, 0.30)),
           ("torque_rod", (1.15, -0.05, 0.28)))           # torque rod body end


def _interface_table() -> tuple[tuple[str, tuple[float, float, float]], ...]:
    rows = []
    for corner_points, corners in ((_FRONT_LEFT, ("fl", "fr")), (_REAR_LEFT, ("rl", "rr"))):
        for corner in corners:
            sign = 1.0 if corner[1] == "l" else -1.0
            rows += [(f"{name}_{corner}", (x, sign * y, z)) for name, (x, y, z) in corner_points]
    return tuple(rows) + _ENGINE


INTERFACE_POINTS: dict[str, tuple[float, float, float]] = dict(_interface_table())
INTERFACE_IDS: dict[str, int] = {name: i + 1 for i, name in enumerate(INTERFACE_POINTS)}
DOME_NAMES = ("dome_fl", "dome_fr", "dome_rl", "dome_rr")
FRAME_FIRST_ID = 101

# --- material and sections -------------------------------------------------------------------
STEEL_E = 210e9        # [Pa] Young's modulus, mild/HSLA body steel
STEEL_NU = 0.3
STEEL_RHO = 7850.0     # [kg/m³]


@dataclass(frozen=True)
class Box:
    """Thin-walled closed rectangular steel tube: outer width ``b`` (along the element's local
    y), outer height ``h`` (local z), wall ``t`` [m].  Beam-frame equivalent of a spot-welded
    hat section with its closing panel (the usual simplified body-in-white idealisation)."""

    b: float
    h: float
    t: float

    def section(self, stiffness_factor: float = 1.0) -> BeamSection:
        """Steel section; E and G multiplied by ``stiffness_factor`` (joint efficiency)."""
        b, h, t = self.b, self.h, self.t
        bi, hi = b - 2 * t, h - 2 * t
        bm, hm = b - t, h - t                    # wall mid-line
        E = STEEL_E * stiffness_factor
        return BeamSection(E=E, G=E / (2 * (1 + STEEL_NU)), A=b * h - bi * hi,
                           Iy=(b * h**3 - bi * hi**3) / 12, Iz=(h * b**3 - hi * bi**3) / 12,
                           J=2 * t * bm**2 * hm**2 / (bm + hm),    # Bredt, closed thin wall
                           rho=STEEL_RHO)


def _mm(b: float, h: float, t: float) -> Box:
    return Box(b / 1000, h / 1000, t / 1000)


# Member families: b x h x t [mm].  Local axes (fe_beam default orientation): horizontal members
# b = horizontal width across the member, h = vertical depth; (near-)vertical members b along
# global y, h along global x.  Values are estimates for a 2010s mid-size sedan body (sheet
# gauges 0.8-2.0 mm, sill/rail/B-pillar with reinforcements folded into the wall thickness),
# then calibrated to the target frequencies (torsion 22-30 Hz, vertical bending 25-35 Hz).
SECTIONS: dict[str, Box] = {
    "sill":            _mm(110, 160, 2.0),   # rocker with inner reinforcement
    "front_rail":      _mm(80, 120, 2.4),
    "floor_rail":      _mm(70, 70, 1.6),     # front rail extension under the floor
    "rear_rail":       _mm(70, 100, 1.9),
    "tunnel":          _mm(160, 110, 1.2),
    "floor_cross":     _mm(90, 60, 1.4),     # front/middle/rear seat cross members, kick-up
    "rear_floor_cross": _mm(80, 60, 1.4),
    "hinge_pillar":    _mm(120, 160, 1.8),
    "a_pillar":        _mm(70, 90, 1.6),
    "b_pillar":        _mm(70, 160, 1.8),
    "rear_pillar":     _mm(70, 120, 1.4),    # rear door shut pillar (quarter front)
    "c_pillar":        _mm(80, 120, 1.4),
    "roof_rail":       _mm(80, 90, 1.6),
    "roof_bow":        _mm(90, 50, 1.4),
    "header":          _mm(110, 60, 1.6),     # windshield and backlight headers
    "cowl":            _mm(120, 120, 1.2),   # cowl / dash upper cross member
    "dash_cross":      _mm(100, 80, 1.4),    # firewall lower cross member
    "dash_stiffener":  _mm(60, 60, 1.0),     # firewall vertical stiffeners
    "apron_rail":      _mm(60, 80, 1.7),     # upper apron ("shotgun") rail
    "front_tower":     _mm(70, 70, 2.4),     # strut tower legs (shell tower as 4 struts)
    "rear_tower":      _mm(60, 60, 1.9),
    "quarter_inner":   _mm(60, 100, 1.4),    # rear quarter inner / package shelf side
    "parcel_shelf":    _mm(100, 50, 1.0),
    "wheelhouse":      _mm(60, 80, 1.2),     # sill end to rear rail (rear wheelhouse front)
    "rad_support":     _mm(50, 60, 1.4),
    "bumper":          _mm(60, 100, 2.0),
    "crash_box":       _mm(80, 80, 1.6),
    "rear_panel":      _mm(60, 100, 1.4),
    "subframe":        _mm(80, 60, 2.5),     # front suspension member (bolted, stiff)
    "subframe_mount":  _mm(60, 60, 3.0),
    "rear_member":     _mm(70, 60, 2.0),     # rear suspension member
    "bracket":         _mm(60, 60, 6.0),     # short stiff brackets of interface nodes
}
# Joint efficiency: a beam frame with rigid joints is much stiffer than the spot-welded shell
# body it idealises (joint flexibility, panel buckling, section distortion), above all around
# the large door and window openings of the passenger compartment.  E and G of the cabin
# members are multiplied by this calibrated factor (mass unchanged).  The front and rear end
# structures (continuous closed rails, towers), the bolted suspension members, bumper beams,
# crash boxes and the interface brackets keep full steel stiffness.
CABIN_JOINT_EFFICIENCY = 0.4
CABIN_FAMILIES = frozenset({"sill", "floor_rail", "tunnel", "floor_cross", "hinge_pillar",
                            "a_pillar", "b_pillar", "rear_pillar", "c_pillar", "roof_rail",
                            "roof_bow", "header", "cowl", "dash_cross", "dash_stiffener",
                            "parcel_shelf", "wheelhouse"})
MAX_ELEMENT_LENGTH = 0.26   # [m] members are split into elements no longer than this

# Bonded glass: the windshield and the backlight carry in-plane shear through their urethane
# bond (a first-order contributor to body torsion stiffness).  Each is an X of two
# single-element diagonals (no interior nodes, so no local modes) whose axial area gives the
# panel shear stiffness G t a / b of an a x b panel:  A = G t d³ / (2 E a b), d = diagonal
# length, with a steel-equivalent effective shear thickness t [m] (4.7 mm laminated glass,
# G ≈ 0.35 G_steel, knocked down for the bond-line compliance).  The glass mass is
# non-structural mass (NSM_ITEMS); the diagonals carry only a nominal density.  Floor, roof,
# dash and shelf panels are not modelled as shear panels: their contribution is part of the
# calibrated cabin joint efficiency.
PANEL_THICKNESS: dict[str, float] = {
    "windshield": 0.50e-3,
    "backlight": 0.50e-3,
}
PANEL_G = STEEL_E / (2 * (1 + STEEL_NU))    # steel shear modulus (t is steel-equivalent)
PANEL_RHO = 1.0                              # [kg/m³] nominal (mass is in NSM_ITEMS)

# --- non-structural mass ---------------------------------------------------------------------
# (name, mass [kg], member families, selection box (xmin, xmax, ymin, ymax, zmin, zmax)):
# the mass is spread equally over the frame nodes of those families inside the box.
# Estimates for the trimmed body (no powertrain, no wheels/carriers, no occupants).
_ALL = (-9.0, 9.0, -9.0, 9.0, -9.0, 9.0)
NSM_ITEMS: tuple[tuple[str, float, tuple[str, ...], tuple[float, ...]], ...] = (
    ("front doors (2 x 28 kg, hinge and latch pillars)", 56.0, ("hinge_pillar", "b_pillar"),
     (-0.2, 1.1, -9, 9, 0.3, 1.2)),
    ("rear doors (2 x 22 kg)", 44.0, ("b_pillar", "rear_pillar"), (-1.1, -0.1, -9, 9, 0.3, 1.2)),
    ("hood", 16.0, ("apron_rail", "rad_support", "cowl"), (0.9, 2.3, -9, 9, 0.6, 1.0)),
    ("front fenders, headlamps", 14.0, ("apron_rail",), _ALL),
    ("front bumper fascia, absorber, grille", 12.0, ("bumper", "rad_support"), _ALL),
    ("radiator, condenser, fan, coolant", 18.0, ("rad_support",), _ALL),
    ("battery (front left)", 15.0, ("front_rail",), (1.75, 2.25, 0.0, 9, -9, 9)),
    ("windshield", 14.0, ("a_pillar", "header", "cowl"), (0.2, 1.1, -9, 9, 0.8, 1.5)),
    ("backlight", 10.0, ("c_pillar", "parcel_shelf"), (-1.7, -0.9, -9, 9, 0.9, 1.5)),
    ("roof panel, headliner", 18.0, ("roof_rail", "roof_bow", "header"), _ALL),
    ("instrument panel, HVAC, cross-car beam", 35.0, ("cowl", "hinge_pillar"),
     (0.9, 1.1, -9, 9, 0.5, 1.0)),
    ("steering column and pedals (left)", 8.0, ("cowl", "dash_cross"), (0.9, 1.1, 0.1, 9, 0, 1)),
    ("steering rack", 10.0, ("subframe",), (1.1, 1.3, -9, 9, -9, 9)),
    ("front seats (2 x 20 kg)", 40.0, ("floor_cross", "floor_rail", "tunnel"),
     (-0.25, 0.5, -9, 9, -9, 9)),
    ("rear seat", 25.0, ("floor_cross", "parcel_shelf"), (-1.2, -0.5, -9, 9, -9, 9)),
    ("carpet, sound deadening", 30.0, ("floor_cross", "floor_rail", "tunnel", "sill"), _ALL),
    ("floor pan panels", 30.0, ("floor_cross", "floor_rail", "tunnel"), _ALL),
    ("body side outer panels", 20.0, ("sill", "quarter_inner", "rear_pillar"), _ALL),
    ("trunk lid", 12.0, ("rear_panel", "quarter_inner"), (-2.5, -1.5, -9, 9, 0.7, 1.1)),
    ("trunk trim, spare wheel, tools", 20.0, ("rear_rail", "rear_floor_cross"),
     (-2.5, -1.7, -9, 9, -9, 9)),
    ("rear bumper fascia, absorber, lamps", 14.0, ("bumper", "rear_panel"),
     (-9, -2.0, -9, 9, -9, 9)),
    ("fuel tank and fuel (~40 l)", 40.0, ("floor_cross", "floor_rail", "tunnel"),
     (-1.0, -0.5, -9, 9, -9, 9)),
    ("exhaust system", 20.0, ("tunnel", "rear_floor_cross"), _ALL),
    ("wiring harness", 20.0, ("sill", "cowl", "front_rail"), _ALL),
)
# Calibration groups (solved masses, >= 0): remaining panels, sealer, paint, small trim, and a
# front-right group that balances the left-side battery, steering column and engine-mount
# brackets (CoG on y = 0).
CALIBRATION_GROUPS: tuple[tuple[str, tuple[str, ...], tuple[float, ...]], ...] = (
    ("misc mass, floor", ("floor_cross", "floor_rail", "sill", "rear_floor_cross"), _ALL),
    ("misc mass, rear quarters and package shelf", ("quarter_inner", "parcel_shelf", "rear_panel"),
     (-2.5, -1.0, -9, 9, -9, 9)),
    ("misc mass, upper body", ("roof_rail", "roof_bow", "header", "a_pillar"), _ALL),
    ("front right: washer reservoir, air box, fuse box (y balance)", ("front_rail",),
     (1.75, 2.25, -9, 0.0, -9, 9)),
)


# --- geometry --------------------------------------------------------------------------------
@dataclass
class _Frame:
    """Node registry (coincident points merge), elements and member bookkeeping."""

    xyz: list[tuple[float, float, float]] = field(default_factory=list)
    ids: list[int] = field(default_factory=list)
    index: dict[tuple[int, int, int], int] = field(default_factory=dict)
    families: dict[int, set[str]] = field(default_factory=dict)
    elements: list[BeamElement] = field(default_factory=list)
    element_family: list[str] = field(default_factory=list)
    members: list[tuple[str, float]] = field(default_factory=list)   # (family, length)
    next_id: int = FRAME_FIRST_ID

    def node(self, p: Sequence[float], node_id: int | None = None) -> int:
        key = tuple(int(round(c * 1e6)) for c in p)                   # µm grid
        if key in self.index:
            found = self.ids[self.index[key]]
            if node_id is not None and found != node_id:
                raise ValueError(f"point {tuple(p)} already has node {found}")
            return found
        if node_id is None:
            node_id, self.next_id = self.next_id, self.next_id + 1
        self.index[key] = len(self.ids)
        self.ids.append(node_id)
        self.xyz.append(tuple(float(c) for c in p))
        self.families[node_id] = set()
        return node_id

    def member(self, family: str, points: Iterable[Sequence[float]]) -> None:
        """Polyline member through ``points``; each segment split into equal elements
        of at most MAX_ELEMENT_LENGTH."""
        sec = SECTIONS[family].section(CABIN_JOINT_EFFICIENCY if family in CABIN_FAMILIES
                                       else 1.0)
        pts = [np.asarray(p, float) for p in points]
        for a, b in zip(pts[:-1], pts[1:]):
            length = float(np.linalg.norm(b - a))
            n = max(1, math.ceil(length / MAX_ELEMENT_LENGTH - 1e-9))
            chain = [self.node(a + (b - a) * i / n) for i in range(n + 1)]
            for n1, n2 in zip(chain[:-1], chain[1:]):
                self.elements.append(BeamElement(n1, n2, sec))
                self.element_family.append(family)
                self.families[n1].add(family)
                self.families[n2].add(family)
            self.members.append((family, length))

    def panel(self, family: str, corners: Sequence[Sequence[float]]) -> None:
        """Shear panel on the quadrilateral ``corners`` (in order around the edge): two
        single-element diagonals, see :data:`PANEL_THICKNESS`."""
        c = [np.asarray(p, float) for p in corners]
        a = 0.5 * (np.linalg.norm(c[1] - c[0]) + np.linalg.norm(c[2] - c[3]))
        b = 0.5 * (np.linalg.norm(c[3] - c[0]) + np.linalg.norm(c[2] - c[1]))
        for p, q in ((c[0], c[2]), (c[1], c[3])):
            d = float(np.linalg.norm(q - p))
            area = PANEL_G * PANEL_THICKNESS[family] * d**3 / (2 * STEEL_E * a * b)
            inertia = area**2 / (4 * np.pi)                           # solid round bar
            sec = BeamSection(E=STEEL_E, G=PANEL_G, A=area, Iy=inertia, Iz=inertia,
                              J=2 * inertia, rho=PANEL_RHO)
            n1, n2 = self.node(p), self.node(q)
            self.elements.append(BeamElement(n1, n2, sec))
            self.element_family.append(family)
            self.members.append((family, d))

    def sym(self, family: str, points: Iterable[Sequence[float]]) -> None:
        """The member on the left (as given, y >= 0) and its mirror image on the right."""
        pts = [tuple(p) for p in points]
        self.member(family, pts)
        self.member(family, [(x, -y, z) for x, y, z in pts])

    def cross(self, family: str, half: Iterable[Sequence[float]]) -> None:
        """Cross-car member through the left half points (outboard to y = 0) and their
        mirror images."""
        pts = [tuple(p) for p in half]
        right = [(x, -y, z) for x, y, z in reversed(pts) if y != 0.0]
        self.member(family, pts + right)


def _rail_z(x: float) -> float:
    """Rear rail centreline height: 0.35 m at the kick-up (x = -1.15), 0.38 m at the rear."""
    return 0.35 + 0.03 * (-1.15 - x) / (2.38 - 1.15)


def _geometry() -> _Frame:
    f = _Frame()
    for name, p in INTERFACE_POINTS.items():
        f.node(p, INTERFACE_IDS[name])
    ip = INTERFACE_POINTS

    # Sills (rockers), hinge pillar foot x = 1.00 to rear wheelhouse x = -1.00.
    sill_x = (1.00, 0.85, 0.40, -0.15, -0.55, -0.90, -1.00)
    f.sym("sill", [(x, 0.72, 0.22) for x in sill_x])
    # Front rails: bumper x = 2.30, level z = 0.48 to x = 1.10, kick-down through the firewall
    # (1.00, z 0.40) to the floor (x 0.85, z 0.22), then floor rails to the kick-up x = -0.90.
    rail_x = (2.30, 2.20, 2.00, 1.76, 1.60, 1.55, 1.41, 1.30, 1.10)
    f.sym("front_rail", [(x, 0.45, 0.48) for x in rail_x]
          + [(1.00, 0.44, 0.40), (0.85, 0.44, 0.22)])
    f.sym("floor_rail", [(x, 0.44, 0.22) for x in (0.85, 0.40, -0.15, -0.55, -0.90)])
    # Rear rails: kick-up to z 0.35 at x = -1.15, to the rear panel x = -2.38.
    rr_x = (-1.15, -1.20, -1.25, -1.40, -1.55, -1.60, -2.00, -2.38)
    f.sym("rear_rail", [(-0.90, 0.44, 0.22)] + [(x, 0.50, _rail_z(x)) for x in rr_x])
    f.sym("wheelhouse", [(-1.00, 0.72, 0.22), (-1.15, 0.50, 0.35)])
    # Tunnel (y = 0, z = 0.30) from the dash to the kick-up.
    f.member("tunnel", [(x, 0.0, 0.30) for x in (1.00, 0.85, 0.40, -0.15, -0.55, -0.90)])
    # Floor cross members (sill - floor rail - tunnel).
    for x in (0.85, 0.40, -0.15, -0.55):
        f.cross("floor_cross", [(x, 0.72, 0.22), (x, 0.44, 0.22), (x, 0.0, 0.30)])
    f.cross("floor_cross", [(-0.90, 0.72, 0.22), (-0.90, 0.64, 0.22), (-0.90, 0.44, 0.22),
                            (-0.90, 0.0, 0.30)])                    # kick-up (rear seat) member
    for x in (-1.20, -2.00):
        f.cross("rear_floor_cross", [(x, 0.50, _rail_z(x)), (x, 0.0, _rail_z(x))])

    # Dash: hinge pillars, firewall lower cross member, stiffeners, cowl.
    f.sym("hinge_pillar", [(1.00, 0.72, z) for z in (0.22, 0.40, 0.65, 0.88)])
    f.cross("dash_cross", [(1.00, 0.72, 0.40), (1.00, 0.44, 0.40), (1.00, 0.0, 0.40)])
    f.member("dash_stiffener", [(1.00, 0.0, 0.30), (1.00, 0.0, 0.40), (1.00, 0.0, 0.88)])
    f.sym("dash_stiffener", [(1.00, 0.44, 0.40), (1.00, 0.44, 0.88)])
    f.cross("cowl", [(1.00, 0.72, 0.88), (1.00, 0.44, 0.88), (1.00, 0.0, 0.88)])

    # Greenhouse: A-pillars, roof rails, B-pillars, rear door shut pillars, C-pillars.
    f.sym("a_pillar", [(1.00, 0.72, 0.88), (0.30, 0.64, 1.38)])
    f.sym("roof_rail", [(0.30, 0.64, 1.38), (-0.15, 0.63, 1.41), (-0.55, 0.62, 1.40),
                        (-0.95, 0.60, 1.36)])
    f.sym("b_pillar", [(-0.15, 0.72, 0.22), (-0.15, 0.70, 0.60), (-0.15, 0.68, 0.90),
                       (-0.15, 0.63, 1.41)])
    f.sym("rear_pillar", [(-1.00, 0.72, 0.22), (-1.00, 0.70, 0.60), (-1.00, 0.68, 0.90),
                          (-0.95, 0.60, 1.36)])
    f.sym("c_pillar", [(-0.95, 0.60, 1.36), (-1.60, 0.64, 0.98)])
    f.cross("header", [(0.30, 0.64, 1.38), (0.30, 0.0, 1.41)])                    # front header
    f.cross("roof_bow", [(-0.15, 0.63, 1.41), (-0.15, 0.0, 1.45)])
    f.cross("roof_bow", [(-0.55, 0.62, 1.40), (-0.55, 0.0, 1.44)])
    f.cross("header", [(-0.95, 0.60, 1.36), (-0.95, 0.0, 1.39)])                  # rear header

    # Rear quarter inner / package shelf side, parcel shelf, rear panel, rear bumper beam.
    f.sym("quarter_inner", [(-1.00, 0.68, 0.90), (-1.10, 0.67, 0.91), (-1.40, 0.66, 0.94),
                            (-1.60, 0.64, 0.98), (-2.00, 0.62, 0.88), (-2.38, 0.60, 0.80)])
    f.cross("parcel_shelf", [(-1.10, 0.67, 0.91), (-1.10, 0.0, 0.93)])
    f.cross("parcel_shelf", [(-1.60, 0.64, 0.98), (-1.60, 0.0, 0.98)])
    f.cross("rear_panel", [(-2.38, 0.60, 0.80), (-2.38, 0.0, 0.80)])
    f.sym("rear_panel", [(-2.38, 0.60, 0.80), (-2.38, 0.50, _rail_z(-2.38))])
    f.cross("rear_panel", [(-2.38, 0.50, _rail_z(-2.38)), (-2.38, 0.0, _rail_z(-2.38))])
    f.sym("crash_box", [(-2.38, 0.50, _rail_z(-2.38)), (-2.43, 0.50, 0.40)])
    f.cross("bumper", [(-2.43, 0.62, 0.40), (-2.43, 0.50, 0.40), (-2.43, 0.0, 0.40)])

    # Rear strut towers: dome to the rear rail (two legs) and to the quarter inner.
    for sgn in (1.0, -1.0):
        dome = ip["dome_rl" if sgn > 0 else "dome_rr"]
        for p in ((-1.25, 0.50, _rail_z(-1.25)), (-1.55, 0.50, _rail_z(-1.55)),
                  (-1.40, 0.66, 0.94), (-1.10, 0.67, 0.91)):
            f.member("rear_tower", [dome, (p[0], sgn * p[1], p[2])])
    # Rear suspension member: cross beams through the lateral link inner points, side members
    # at y = +-0.50 hanging from the rear rails on four brackets.
    f.cross("rear_member", [(-1.307, 0.50, 0.219), ip["lateral_link1_rl"], (-1.307, 0.0, 0.219)])
    f.cross("rear_member", [(-1.487, 0.50, 0.229), ip["lateral_link2_rl"], (-1.487, 0.0, 0.229)])
    f.sym("rear_member", [(-1.20, 0.50, 0.22), (-1.307, 0.50, 0.219), (-1.487, 0.50, 0.229),
                          (-1.60, 0.50, 0.23)])
    for x in (-1.20, -1.60):
        f.sym("subframe_mount", [(x, 0.50, 0.22 if x > -1.3 else 0.23), (x, 0.50, _rail_z(x))])
    # Strut rod body end: bracket to the kick-up cross member.
    f.sym("bracket", [ip["strut_rod_rl"], (-0.90, 0.64, 0.22)])

    # Front end: upper apron rails, strut towers, radiator support, bumper beam.
    f.sym("apron_rail", [(1.00, 0.72, 0.88), (1.30, 0.69, 0.82), (1.55, 0.67, 0.78),
                         (1.90, 0.62, 0.76), (2.20, 0.58, 0.75)])
    for sgn in (1.0, -1.0):
        dome = ip["dome_fl" if sgn > 0 else "dome_fr"]
        for p in ((1.30, 0.45, 0.48), (1.55, 0.45, 0.48), (1.30, 0.69, 0.82), (1.55, 0.67, 0.78)):
            f.member("front_tower", [dome, (p[0], sgn * p[1], p[2])])
        f.member("front_tower", [dome, (1.41, sgn * 0.45, 0.48)])
    f.cross("rad_support", [(2.20, 0.58, 0.75), (2.20, 0.0, 0.75)])                 # upper
    f.sym("rad_support", [(2.20, 0.58, 0.75), (2.20, 0.45, 0.48)])                  # sides
    f.cross("rad_support", [(2.20, 0.45, 0.48), (2.20, 0.0, 0.40)])                 # lower tie bar
    f.member("rad_support", [(2.20, 0.0, 0.40), (2.20, 0.0, 0.75)])                 # latch post
    f.sym("crash_box", [(2.30, 0.45, 0.48), (2.36, 0.45, 0.48)])
    f.cross("bumper", [(2.36, 0.62, 0.48), (2.36, 0.45, 0.48), (2.36, 0.0, 0.48)])

    # Front suspension member (subframe): side members through the lower rod inner points,
    # front cross member, rear cross member carrying the steering rack; mounted on the rails
    # (front towers) and under the toe board on the floor rails.
    f.sym("subframe", [(1.76, 0.40, 0.24), ip["lower_rod1_fl"], ip["lower_rod2_fl"],
                       (1.22, 0.43, 0.20), (0.85, 0.44, 0.22)])
    f.cross("subframe", [(1.76, 0.40, 0.24), (1.76, 0.0, 0.24)])
    f.cross("subframe", [(1.22, 0.43, 0.20), (1.22, 0.255, 0.21), (1.22, 0.0, 0.21)])
    f.sym("subframe_mount", [(1.76, 0.40, 0.24), (1.76, 0.45, 0.48)])
    f.sym("bracket", [ip["tie_rod_fl"], (1.22, 0.255, 0.21)])                        # rack mounts
    # Engine mounts and torque rod end on short stiff brackets (where vehicle_data.py puts them).
    f.member("bracket", [ip["engine_mount_right"], (1.60, -0.45, 0.48)])
    f.member("bracket", [ip["engine_mount_right"], (1.55, -0.67, 0.78)])
    f.member("bracket", [ip["engine_mount_left"], (1.55, 0.45, 0.48)])
    f.member("bracket", [ip["engine_mount_left"], (1.55, 0.67, 0.78)])
    f.member("bracket", [ip["engine_mount_rear"], (1.22, 0.0, 0.21)])
    f.member("bracket", [ip["engine_mount_rear"], (1.22, 0.255, 0.21)])
    f.member("bracket", [ip["torque_rod"], (1.22, 0.0, 0.21)])
    f.member("bracket", [ip["torque_rod"], (1.22, -0.255, 0.21)])

    # Bonded glass shear panels.
    f.panel("windshield", [(1.00, 0.72, 0.88), (0.30, 0.64, 1.38), (0.30, -0.64, 1.38),
                           (1.00, -0.72, 0.88)])
    f.panel("backlight", [(-0.95, 0.60, 1.36), (-1.60, 0.64, 0.98), (-1.60, -0.64, 0.98),
                          (-0.95, -0.60, 1.36)])
    return f


# --- mass ------------------------------------------------------------------------------------
def _select(frame: _Frame, families: Sequence[str], box: Sequence[float]) -> list[int]:
    x0, x1, y0, y1, z0, z1 = box
    out = []
    for node_id, (x, y, z) in zip(frame.ids, frame.xyz):
        if frame.families[node_id] & set(families) and x0 <= x <= x1 and y0 <= y <= y1 \
                and z0 <= z <= z1:
            out.append(node_id)
    if not out:
        raise ValueError(f"no frame nodes of {families} in {box}")
    return out


@dataclass(frozen=True, eq=False)
class BodyFE:
    """The assembled car body FE model and its bookkeeping.

    fe:               FE model (vehicle frame, 6 DOFs per node, SI units).
    structural_mass:  steel mass of the beam frame [kg].
    nsm:              non-structural masses [kg] by item (including the calibration groups).
    point_mass:       (n_nodes,) lumped non-structural translational mass per node row [kg].
    member_lengths:   total length [m] of every member family.
    n_elements:       number of beam elements.
    """

    fe: FEModel
    structural_mass: float
    nsm: dict[str, float]
    point_mass: np.ndarray
    member_lengths: dict[str, float]
    n_elements: int


@lru_cache(maxsize=1)
def build_body_fe() -> BodyFE:
    """Build the car body FE model (deterministic; cached, treat as read-only)."""
    frame = _geometry()
    order = np.argsort(frame.ids, kind="stable")
    ids = np.asarray(frame.ids, dtype=np.int64)[order]
    xyz = np.asarray(frame.xyz)[order]
    nodes = NodeTable(ids, xyz, 6)
    steel = assemble(nodes, frame.elements, lumped=False)
    row = {int(i): r for r, i in enumerate(ids)}
    steel_mass = float(nodal_point_masses(steel).sum())

    point = np.zeros(nodes.n_nodes)
    nsm: dict[str, float] = {}
    for name, mass, families, box in NSM_ITEMS:
        sel = _select(frame, families, box)
        point[[row[i] for i in sel]] += mass / len(sel)
        nsm[name] = mass
    # calibration: masses a_g of the groups so that total mass and first moment are exact
    base_m = steel_mass + point.sum()
    steel_first = rigid_mass_properties(steel, np.zeros(3))[1]
    base_first = steel_first + point @ xyz
    target = np.array([BODY_MASS, *(BODY_MASS * np.asarray(BODY_COG))])
    columns, shapes = [], []
    for _, families, box in CALIBRATION_GROUPS:
        shape = np.zeros(nodes.n_nodes)
        sel = _select(frame, families, box)
        shape[[row[i] for i in sel]] = 1.0 / len(sel)
        shapes.append(shape)
        columns.append(np.concatenate([[1.0], shape @ xyz]))
    a = np.linalg.solve(np.array(columns).T, target - np.concatenate([[base_m], base_first]))
    if np.any(a < 0):
        raise ValueError(f"calibration masses must be >= 0, got {a}")
    for (name, _, _), mass, shape in zip(CALIBRATION_GROUPS, a, shapes):
        point += mass * shape
        nsm[name] = float(mass)

    lumped = sparse.diags(np.repeat(point, 6) * np.tile([1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
                                                        nodes.n_nodes))
    fe = FEModel(M=(steel.M + lumped).tocsr(), K=steel.K, nodes=nodes)
    lengths: dict[str, float] = {}
    for family, length in frame.members:
        lengths[family] = lengths.get(family, 0.0) + length
    return BodyFE(fe=fe, structural_mass=steel_mass, nsm=nsm, point_mass=point,
                  member_lengths=lengths, n_elements=len(frame.elements))


# --- interface ---------------------------------------------------------------------------------
def interface_node_ids() -> dict[str, int]:
    """FE node id of every interface node by name, e.g. ``{"dome_fl": 1, ...}`` (20 nodes:
    per corner ``dome``, front ``lower_rod1``, ``lower_rod2``, ``tie_rod``, rear
    ``lateral_link1``, ``lateral_link2``, ``strut_rod`` with suffix ``_fl/_fr/_rl/_rr``, and
    ``engine_mount_right/left/rear``, ``torque_rod``).  Positions: :data:`INTERFACE_POINTS`."""
    return dict(INTERFACE_IDS)


def boundary_node_ids() -> list[int]:
    """The four strut domes (boundary nodes of the reduction), order fl, fr, rl, rr."""
    return [INTERFACE_IDS[n] for n in DOME_NAMES]


def car_body_inertia() -> np.ndarray:
    """(3, 3) rigid inertia tensor [kg m²] of the car body about its CoG, vehicle axes, from the
    FE mass matrix (for the rigid-car-body variant)."""
    fe = build_body_fe().fe
    m, mc0, _ = rigid_mass_properties(fe, np.zeros(3))
    _, _, J = rigid_mass_properties(fe, mc0 / m)
    return (J + J.T) / 2


def mass_properties() -> tuple[float, np.ndarray, np.ndarray]:
    """(mass [kg], CoG [m] in the vehicle frame, inertia about the CoG [kg m²])."""
    m, mc0, _ = rigid_mass_properties(build_body_fe().fe, np.zeros(3))
    return m, mc0 / m, car_body_inertia()


def reduce_body(body: BodyFE | None = None) -> SID:
    """The 12 + 28 free-free SID of the car body (mean-axis frame at the CoG, vehicle axes)."""
    fe = (body or build_body_fe()).fe
    return sid_from_fe(fe.M, fe.K, fe.nodes, mode="free", boundary_nodes=boundary_node_ids(),
                       boundary_dofs="translations", n_inner=N_INNER,
                       interface_nodes=list(INTERFACE_IDS.values()), damping=DAMPING,
                       origin="cog", name=SID_NAME)


# --- mode identification -----------------------------------------------------------------------
STATION = 0.25    # [m] length of the x stations of the section fit


@dataclass(frozen=True)
class ModeInfo:
    """One free-free elastic FE mode.

    freq_hz:    natural frequency [Hz].
    kind:       ``torsion``, ``vertical bending``, ``lateral bending`` (global, first or higher:
                ``nodes`` says which) or ``local <region> (sym|antisym)``.
    symmetric:  share of the kinetic energy in the mirror-symmetric part (1 symmetric,
                0 antisymmetric).
    beam:       share of the kinetic energy captured by section-rigid station motions
                (sway s(x), heave w(x), twist θ(x)), i.e. how global (beam-like) the mode is.
    twist, heave, sway:  split of that captured energy between θ, w and s.
    nodes:      sign changes of the dominant station profile (1 = first torsion, 2 = first
                bending of a free-free body).
    """

    freq_hz: float
    kind: str
    symmetric: float
    beam: float
    twist: float
    heave: float
    sway: float
    nodes: int


def _mirror_rows(nodes: NodeTable) -> np.ndarray:
    """Row of the mirror image (y -> -y) of every node, -1 if it has none."""
    key = {tuple(np.round(p * 1e6).astype(int)): r for r, p in enumerate(nodes.xyz)}
    return np.array([key.get(tuple(np.round(p * np.array([1e6, -1e6, 1e6])).astype(int)), -1)
                     for p in nodes.xyz])


def _sign_changes(profile: np.ndarray) -> int:
    big = profile[np.abs(profile) > 0.15 * np.max(np.abs(profile))]
    return int(np.sum(np.sign(big[1:]) != np.sign(big[:-1])))


def classify_modes(n_modes: int = 10, body: BodyFE | None = None) -> list[ModeInfo]:
    """The lowest ``n_modes`` elastic free-free modes, typed programmatically.

    Symmetry: with S = diag(1, -1, 1) on nodal translations, the symmetric part of a mode u is
    (u + S u_mirror) / 2 (the few bracket nodes without a mirror image count as antisymmetric).
    Section fit: the nodes are grouped in x stations of :data:`STATION`; in each station the
    lateral and vertical translations are fitted (nodal-mass weighted least squares) by a
    section-rigid motion u_y = s - θ (z - z_G), u_z = w + θ y (sway s, heave w, twist θ about
    the x axis through the CoG height z_G); the part of s(x) proportional to θ(x) is then moved
    to the twist (twist about the mode's own axis height, kept within 0..1.5 m).  A mode is
    global when that fit captures at least half of its kinetic energy (``beam`` >= 0.5), then

    - ``torsion``: antisymmetric (``symmetric`` < 0.2) and twist carries >= 60 % of it;
    - ``vertical bending``: symmetric (> 0.8) and heave carries >= 60 %;
    - ``lateral bending``: antisymmetric and sway carries >= 60 %;
    - ``torsion + lateral bending``: antisymmetric, neither dominates;

    otherwise it is ``local`` in the region holding most of its kinetic energy (front end
    x > 1.0, rear end x < -1.0, cabin).  ``nodes`` counts the sign changes of the dominant
    profile (first torsion: 1, first bending: 2).
    """
    body = body or build_body_fe()
    fe = body.fe
    lam, X = lowest_modes(fe.K, fe.M, 6 + n_modes)
    nodes = fe.nodes
    mn = nodal_point_masses(fe)
    t = nodes.translation_dofs()
    xyz = nodes.xyz
    z_g = float(mn @ xyz[:, 2] / mn.sum())
    mirror = _mirror_rows(nodes)
    has = mirror >= 0
    S = np.array([1.0, -1.0, 1.0])
    station = np.round(xyz[:, 0] / STATION).astype(int)
    stations = np.unique(station)
    out = []
    for k in range(6, 6 + n_modes):
        u = X[:, k][t]
        sym_part = np.zeros_like(u)
        sym_part[has] = (u[has] + S * u[mirror[has]]) / 2
        e_sym = np.einsum("n,ni,ni->", mn, sym_part, sym_part)
        e_all = np.einsum("n,ni,ni->", mn, u, u)
        symmetric = float(e_sym / e_all)
        prof = np.zeros((stations.size, 3))               # (s, w, θ) per station
        for j, st in enumerate(stations):
            sel = station == st
            m, y, z = mn[sel], xyz[sel, 1], xyz[sel, 2] - z_g
            n = int(sel.sum())
            A = np.zeros((2 * n, 3))
            A[:n, 0], A[:n, 2] = 1.0, -z
            A[n:, 1], A[n:, 2] = 1.0, y
            w = np.sqrt(np.concatenate([m, m]))
            sol = np.linalg.lstsq(A * w[:, None], np.concatenate([u[sel, 1], u[sel, 2]]) * w,
                                  rcond=None)[0]
            prof[j] = sol
        # twist about the mode's own torsion axis z_a (kept within the body): the part of the
        # sway profile proportional to θ is twist about z_a, not sway
        mass = np.array([mn[station == st].sum() for st in stations])
        c = float(mass @ (prof[:, 0] * prof[:, 2]) / max(mass @ prof[:, 2] ** 2, 1e-300))
        c = min(max(c, -z_g), 1.5 - z_g)
        prof[:, 0] -= c * prof[:, 2]
        e_fit = np.zeros(3)
        for j, st in enumerate(stations):
            sel = station == st
            m, y, z = mn[sel], xyz[sel, 1], xyz[sel, 2] - z_g - c
            e_fit += [m.sum() * prof[j, 0] ** 2, m.sum() * prof[j, 1] ** 2,
                      prof[j, 2] ** 2 * np.sum(m * (y**2 + z**2))]
        beam = float(min(e_fit.sum() / e_all, 1.0))
        share = e_fit / e_fit.sum()
        dominant = int(np.argmax(share))
        kind = ""
        if beam >= 0.5:
            if symmetric < 0.2 and share[2] >= 0.6:
                kind = "torsion"
            elif symmetric > 0.8 and share[1] >= 0.6:
                kind = "vertical bending"
            elif symmetric < 0.2 and share[0] >= 0.6:
                kind = "lateral bending"
            elif symmetric < 0.2:
                kind = "torsion + lateral bending"
        if not kind:
            e = mn * np.einsum("ni,ni->n", u, u)
            region = {"front end": e[xyz[:, 0] > 1.0].sum(),
                      "rear end": e[xyz[:, 0] < -1.0].sum(),
                      "cabin": e[np.abs(xyz[:, 0]) <= 1.0].sum()}
            sym = "sym" if symmetric > 0.5 else "antisym"
            kind = f"local {max(region, key=region.get)} ({sym})"
        out.append(ModeInfo(float(np.sqrt(lam[k]) / (2 * np.pi)), kind, symmetric, beam,
                            float(share[2]), float(share[1]), float(share[0]),
                            _sign_changes(prof[:, dominant])))
    return out


def first_mode(kind: str, modes: Sequence[ModeInfo]) -> ModeInfo:
    """The lowest mode of the given kind (``"torsion"``, ``"vertical bending"``)."""
    for m in modes:
        if m.kind == kind:
            return m
    raise LookupError(f"no {kind} mode among the {len(modes)} lowest modes")
