"""Everyday object families with random shape, size and colour, as MJCF snippets (issue 4, item 1).

Families (``styles.OBJECT_VARIANTS`` lists their shape variants):
- ``drawer``: a cabinet with a drawer on a slide joint (0 = closed, negative = pulled out),
- ``lidbox``: a box with a lid on a hinge along its back edge (0 = closed, positive = lifted),
- ``door``: a cabinet with a door on a vertical hinge (0 = closed, positive = swung open),
- ``movable``: free bodies that can be pushed, poked and lifted (cup, bottle, box, can, mug),
- ``tap``: a tap handle on a vertical hinge (a lever, a paddle or a cross handle),
- ``distractor``: books, blocks, fruit, jars and plant pots that should stay where they are.

Each builder works in the object's own frame (front towards -y, base on the table at z = 0), then the
object is placed at ``pos`` with heading ``yaw``. Articulated objects name a ``handle`` site: the point a
hand grasps. Contact groups: object geoms are contype 5 / conaffinity 3 (touch the table, each other
and the hand), scenery geoms 1 / 1.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

OBJ = 'contype="5" conaffinity="3"'
SCENERY = 'contype="1" conaffinity="1"'
VISUAL = 'contype="0" conaffinity="0"'
DISTRACTOR_KINDS = ("book", "block", "fruit", "jar", "pot")


@dataclass
class SceneObject:
    """One object of a scene: its MJCF and what the planner and the outcome checks need to know."""

    name: str
    family: str
    variant: str
    kind: str  # "free" | "slide" | "hinge" | "static"
    body: str  # the body that moves (the free body or the articulated part)
    xml: str
    assets: str
    pos: np.ndarray  # (3,) base position in the world
    yaw: float  # heading (rad) about z
    radius: float  # footprint radius (m)
    height: float  # top height above the table (m)
    joint: str | None = None
    handle_site: str | None = None
    q_init: float = 0.0  # initial joint position of the articulated part
    q_closed: float = 0.0
    q_open: float = 0.0
    exclude: list[tuple[str, str]] = field(default_factory=list)  # body pairs that must not collide

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "family": self.family,
            "variant": self.variant,
            "pos": [round(float(v), 4) for v in self.pos],
            "yaw": round(float(self.yaw), 4),
            "radius": round(self.radius, 4),
            "height": round(self.height, 4),
        }


def _f(v) -> str:
    return " ".join(f"{x:.5g}" for x in np.atleast_1d(v))


def _material(name: str, rgb: np.ndarray, rng: np.random.Generator, metal: bool = False) -> str:
    spec = rng.uniform(0.5, 0.9) if metal else rng.uniform(0.0, 0.4)
    return f'<material name="{name}" rgba="{_f(np.clip(rgb, 0, 1))} 1" specular="{spec:.3g}" shininess="{spec:.3g}"/>'


def _body_open(name: str, pos: np.ndarray, yaw: float) -> str:
    return f'<body name="{name}" pos="{_f(pos)}" euler="0 0 {yaw:.5g}">'


def _shade(rgb: np.ndarray, k: float) -> np.ndarray:
    return np.clip(np.asarray(rgb) * k, 0, 1)


def make_drawer(rng, name: str, variant: str, rgb: np.ndarray, pos: np.ndarray, yaw: float) -> SceneObject:
    """A cabinet (scenery) with a sliding drawer; ``variant`` is the handle: bar, cutout or knob."""
    hx, hy, hz = rng.uniform(0.07, 0.13), rng.uniform(0.07, 0.11), rng.uniform(0.035, 0.065)
    base = rng.choice([0.0, rng.uniform(0.02, 0.08)])
    w = 0.006
    cab_rgb = _shade(rgb, rng.uniform(0.5, 1.2)) if rng.random() < 0.5 else rng.uniform(0.2, 0.9, 3)
    zc = base + hz  # cabinet centre height
    cab = (
        _body_open(f"{name}_cabinet", pos, yaw)
        + (
            f'<geom type="box" size="{hx:.5g} {hy:.5g} {base / 2:.5g}" pos="0 0 {base / 2:.5g}" material="{name}_cab" '
            f"{SCENERY}/>"
            if base > 0
            else ""
        )
        + f'<geom type="box" size="{hx:.5g} {hy:.5g} {w:.5g}" pos="0 0 {zc + hz - w:.5g}" material="{name}_cab" {SCENERY}/>'
        + f'<geom type="box" size="{hx:.5g} {hy:.5g} {w:.5g}" pos="0 0 {base + w:.5g}" material="{name}_cab" {SCENERY}/>'
        + f'<geom type="box" size="{w:.5g} {hy:.5g} {hz:.5g}" pos="{-hx + w:.5g} 0 {zc:.5g}" material="{name}_cab" '
        f"{SCENERY}/>"
        + f'<geom type="box" size="{w:.5g} {hy:.5g} {hz:.5g}" pos="{hx - w:.5g} 0 {zc:.5g}" material="{name}_cab" '
        f"{SCENERY}/>"
        + f'<geom type="box" size="{hx:.5g} {w:.5g} {hz:.5g}" pos="0 {hy - w:.5g} {zc:.5g}" material="{name}_cab" '
        f"{SCENERY}/>"
    )
    # the drawer: inner tray plus a front panel flush with the cabinet front when closed
    ix, iy, iz = hx - 2 * w - 0.002, hy - w, hz - 2 * w - 0.002
    travel = 2 * iy * 0.85
    handle_y = -iy - w
    if variant == "bar":
        hl = ix * rng.uniform(0.3, 0.6)
        handle = (
            f'<geom type="capsule" fromto="{-hl:.5g} {-iy - 0.022:.5g} 0 {hl:.5g} {-iy - 0.022:.5g} 0" size="0.006" '
            f'material="{name}_handle" {OBJ}/>'
            f'<geom type="box" size="0.004 0.01 0.004" pos="{-hl:.5g} {-iy - 0.012:.5g} 0" material="{name}_handle" {OBJ}/>'
            f'<geom type="box" size="0.004 0.01 0.004" pos="{hl:.5g} {-iy - 0.012:.5g} 0" material="{name}_handle" {OBJ}/>'
        )
        handle_pos = (0.0, -iy - 0.022, 0.0)
    elif variant == "knob":
        handle = (
            f'<geom type="sphere" size="0.013" pos="0 {-iy - 0.02:.5g} 0" material="{name}_handle" {OBJ}/>'
            f'<geom type="cylinder" size="0.005 0.006" pos="0 {-iy - 0.009:.5g} 0" euler="1.5708 0 0" '
            f'material="{name}_handle" {OBJ}/>'
        )
        handle_pos = (0.0, -iy - 0.02, 0.0)
    else:  # cutout: a dark finger slot at the top of the front panel
        handle = (
            f'<geom type="box" size="{ix * 0.35:.5g} 0.0015 {iz * 0.18:.5g}" pos="0 {-iy - w - 0.0005:.5g} {iz * 0.6:.5g}" '
            f'rgba="0.05 0.05 0.05 1" {VISUAL}/>'
        )
        handle_pos = (0.0, handle_y - 0.004, iz * 0.6)
    q_open = -travel * rng.uniform(0.6, 0.95)
    drawer = (
        f'<body name="{name}" pos="0 0 {zc:.5g}">'
        f'<joint name="{name}_slide" type="slide" axis="0 1 0" range="{-travel:.5g} 0" damping="4" frictionloss="0.4" '
        f'armature="0.05"/>'
        f'<geom type="box" size="{ix:.5g} {iy:.5g} 0.003" pos="0 0 {-iz:.5g}" material="{name}_mat" mass="0.3" {OBJ}/>'
        f'<geom type="box" size="{ix:.5g} 0.003 {iz:.5g}" pos="0 {iy - 0.003:.5g} 0" material="{name}_mat" {OBJ}/>'
        f'<geom type="box" size="0.003 {iy:.5g} {iz:.5g}" pos="{-ix + 0.003:.5g} 0 0" material="{name}_mat" {OBJ}/>'
        f'<geom type="box" size="0.003 {iy:.5g} {iz:.5g}" pos="{ix - 0.003:.5g} 0 0" material="{name}_mat" {OBJ}/>'
        f'<geom type="box" size="{hx - 0.001:.5g} {w:.5g} {hz - 0.001:.5g}" pos="0 {-iy:.5g} 0" material="{name}_front" '
        f"{OBJ}/>" + handle + f'<site name="{name}_handle" pos="{_f(handle_pos)}" size="0.005"/>'
        "</body></body>"
    )
    assets = (
        _material(f"{name}_cab", cab_rgb, rng)
        + _material(f"{name}_mat", _shade(rgb, 0.8), rng)
        + _material(f"{name}_front", rgb, rng)
        + _material(f"{name}_handle", rng.uniform(0.1, 0.9, 3), rng, metal=True)
    )
    return SceneObject(
        name=name,
        family="drawer",
        variant=variant,
        kind="slide",
        body=name,
        xml=cab + drawer,
        assets=assets,
        pos=np.asarray(pos, float),
        yaw=yaw,
        radius=float(np.hypot(hx, hy)),
        height=float(base + 2 * hz),
        joint=f"{name}_slide",
        handle_site=f"{name}_handle",
        q_closed=0.0,
        q_open=float(q_open),
        exclude=[(f"{name}_cabinet", name)],
    )


def make_lidbox(rng, name: str, variant: str, rgb: np.ndarray, pos: np.ndarray, yaw: float) -> SceneObject:
    """A box with a lid hinged along its back top edge; variants plain, tab (a pull tab) or chest (tall)."""
    hx, hy = rng.uniform(0.06, 0.12), rng.uniform(0.05, 0.09)
    hz = rng.uniform(0.05, 0.08) if variant == "chest" else rng.uniform(0.025, 0.05)
    w = 0.005
    lt = 0.012 if variant == "chest" else 0.006
    box = (
        _body_open(f"{name}_box", pos, yaw)
        + f'<geom type="box" size="{hx:.5g} {hy:.5g} {w:.5g}" pos="0 0 {w:.5g}" material="{name}_box" {SCENERY}/>'
        + f'<geom type="box" size="{hx:.5g} {w:.5g} {hz:.5g}" pos="0 {-hy + w:.5g} {hz:.5g}" material="{name}_box" {SCENERY}/>'
        + f'<geom type="box" size="{hx:.5g} {w:.5g} {hz:.5g}" pos="0 {hy - w:.5g} {hz:.5g}" material="{name}_box" {SCENERY}/>'
        + f'<geom type="box" size="{w:.5g} {hy:.5g} {hz:.5g}" pos="{-hx + w:.5g} 0 {hz:.5g}" material="{name}_box" {SCENERY}/>'
        + f'<geom type="box" size="{w:.5g} {hy:.5g} {hz:.5g}" pos="{hx - w:.5g} 0 {hz:.5g}" material="{name}_box" {SCENERY}/>'
    )
    tab = (
        f'<geom type="box" size="0.015 0.008 0.003" pos="0 {-2 * hy - 0.006:.5g} {lt:.5g}" material="{name}_lid" {OBJ}/>'
        if variant == "tab"
        else ""
    )
    edge = (
        f'<geom type="capsule" fromto="{-hx:.5g} {-2 * hy:.5g} {lt:.5g} {hx:.5g} {-2 * hy:.5g} {lt:.5g}" size="{lt:.5g}" '
        f'material="{name}_lid" {OBJ}/>'
        if variant == "chest"
        else ""
    )
    q_open = rng.uniform(1.75, 2.1)  # an open lid rests against its limit, past upright
    lid = (
        f'<body name="{name}" pos="0 {hy:.5g} {2 * hz:.5g}">'
        f'<joint name="{name}_hinge" type="hinge" axis="-1 0 0" range="0 {q_open:.5g}" damping="0.05" frictionloss="0.01" '
        f'armature="0.002"/>'
        f'<geom type="box" size="{hx + 0.004:.5g} {hy + 0.004:.5g} {lt:.5g}" pos="0 {-hy:.5g} {lt:.5g}" '
        f'material="{name}_lid" mass="0.15" {OBJ}/>'
        + tab
        + edge
        + f'<site name="{name}_handle" pos="0 {-2 * hy - 0.004:.5g} {2 * lt:.5g}" size="0.005"/>'
        "</body></body>"
    )
    assets = _material(f"{name}_box", rgb, rng) + _material(
        f"{name}_lid", _shade(rgb, rng.uniform(0.6, 1.3)), rng
    )
    return SceneObject(
        name=name,
        family="lidbox",
        variant=variant,
        kind="hinge",
        body=name,
        xml=box + lid,
        assets=assets,
        pos=np.asarray(pos, float),
        yaw=yaw,
        radius=float(np.hypot(hx, hy)),
        height=float(2 * hz + 2 * lt),
        joint=f"{name}_hinge",
        handle_site=f"{name}_handle",
        q_closed=0.0,
        q_open=float(q_open),
        exclude=[(f"{name}_box", name)],
    )


def make_door(rng, name: str, variant: str, rgb: np.ndarray, pos: np.ndarray, yaw: float) -> SceneObject:
    """A cabinet with a door on a vertical hinge at its left or right front edge; handle bar or knob."""
    hx, hy, hz = rng.uniform(0.06, 0.1), rng.uniform(0.05, 0.09), rng.uniform(0.06, 0.1)
    w = 0.006
    side = 1.0 if rng.random() < 0.5 else -1.0  # +1: hinge on the left, door extends to +x
    cab = (
        _body_open(f"{name}_cabinet", pos, yaw)
        + f'<geom type="box" size="{hx:.5g} {hy:.5g} {w:.5g}" pos="0 0 {2 * hz - w:.5g}" material="{name}_cab" {SCENERY}/>'
        + f'<geom type="box" size="{hx:.5g} {hy:.5g} {w:.5g}" pos="0 0 {w:.5g}" material="{name}_cab" {SCENERY}/>'
        + f'<geom type="box" size="{w:.5g} {hy:.5g} {hz:.5g}" pos="{-hx + w:.5g} 0 {hz:.5g}" material="{name}_cab" {SCENERY}/>'
        + f'<geom type="box" size="{w:.5g} {hy:.5g} {hz:.5g}" pos="{hx - w:.5g} 0 {hz:.5g}" material="{name}_cab" {SCENERY}/>'
        + f'<geom type="box" size="{hx:.5g} {w:.5g} {hz:.5g}" pos="0 {hy - w:.5g} {hz:.5g}" material="{name}_cab" {SCENERY}/>'
    )
    dw = 2 * hx - 0.002
    hx_free = side * (dw - 0.02)
    if variant == "bar":
        handle = (
            f'<geom type="capsule" fromto="{hx_free:.5g} -0.02 {-hz * 0.35:.5g} {hx_free:.5g} -0.02 {hz * 0.35:.5g}" '
            f'size="0.005" material="{name}_handle" {OBJ}/>'
        )
        hpos = (hx_free, -0.02, 0.0)
    else:
        handle = (
            f'<geom type="sphere" size="0.011" pos="{hx_free:.5g} -0.016 0" material="{name}_handle" {OBJ}/>'
        )
        hpos = (hx_free, -0.016, 0.0)
    q_open = rng.uniform(1.0, 1.6)
    door = (
        f'<body name="{name}" pos="{-side * hx:.5g} {-hy - w:.5g} {hz:.5g}">'
        f'<joint name="{name}_hinge" type="hinge" axis="0 0 {-side:.0f}" range="0 1.7" damping="0.3" '
        f'frictionloss="0.05" armature="0.005"/>'
        f'<geom type="box" size="{dw / 2:.5g} {w:.5g} {hz - 0.001:.5g}" pos="{side * dw / 2:.5g} 0 0" material="{name}_door" '
        f'mass="0.2" {OBJ}/>' + handle + f'<site name="{name}_handle" pos="{_f(hpos)}" size="0.005"/>'
        "</body></body>"
    )
    assets = (
        _material(f"{name}_cab", rng.uniform(0.2, 0.9, 3), rng)
        + _material(f"{name}_door", rgb, rng)
        + _material(f"{name}_handle", rng.uniform(0.1, 0.9, 3), rng, metal=True)
    )
    return SceneObject(
        name=name,
        family="door",
        variant=variant,
        kind="hinge",
        body=name,
        xml=cab + door,
        assets=assets,
        pos=np.asarray(pos, float),
        yaw=yaw,
        radius=float(np.hypot(hx, hy)),
        height=float(2 * hz),
        joint=f"{name}_hinge",
        handle_site=f"{name}_handle",
        q_closed=0.0,
        q_open=float(q_open),
        exclude=[(f"{name}_cabinet", name)],
    )


def make_movable(rng, name: str, variant: str, rgb: np.ndarray, pos: np.ndarray, yaw: float) -> SceneObject:
    """A free object to push, poke or lift: cup, bottle, box, can or mug."""
    mass = rng.uniform(0.12, 0.35)
    fr = f'friction="{rng.uniform(0.5, 0.9):.3g} 0.005 0.0001"'
    mat = f'material="{name}_mat"'
    if variant in ("cup", "mug", "can"):
        r = rng.uniform(0.03, 0.045)
        h = rng.uniform(0.07, 0.11) if variant != "can" else rng.uniform(0.08, 0.12)
        geoms = (
            f'<geom type="cylinder" size="{r:.5g} {h / 2:.5g}" pos="0 0 {h / 2:.5g}" {mat} mass="{mass:.3g}" {fr} {OBJ}/>'
            f'<geom type="cylinder" size="{r * 0.85:.5g} 0.0015" pos="0 0 {h:.5g}" rgba="{_f(_shade(rgb, 0.35))} 1" '
            f"{VISUAL}/>"
        )
        if variant == "mug":
            geoms += (
                f'<geom type="capsule" fromto="{r:.5g} 0 {h * 0.75:.5g} {r + 0.02:.5g} 0 {h * 0.6:.5g}" size="0.006" {mat} {OBJ}/>'
                f'<geom type="capsule" fromto="{r + 0.02:.5g} 0 {h * 0.6:.5g} {r + 0.02:.5g} 0 {h * 0.35:.5g}" size="0.006" '
                f"{mat} {OBJ}/>"
                f'<geom type="capsule" fromto="{r + 0.02:.5g} 0 {h * 0.35:.5g} {r:.5g} 0 {h * 0.25:.5g}" size="0.006" {mat} {OBJ}/>'
            )
        if variant == "can":
            geoms += f'<geom type="cylinder" size="{r * 1.01:.5g} {h * 0.2:.5g}" pos="0 0 {h * 0.5:.5g}" rgba="{_f(rng.uniform(0, 1, 3))} 1" {VISUAL}/>'
        radius = r
    elif variant == "bottle":
        r = rng.uniform(0.026, 0.038)
        h = rng.uniform(0.11, 0.16)
        geoms = (
            f'<geom type="cylinder" size="{r:.5g} {h * 0.35:.5g}" pos="0 0 {h * 0.35:.5g}" {mat} mass="{mass:.3g}" {fr} {OBJ}/>'
            f'<geom type="cylinder" size="{r * 0.45:.5g} {h * 0.15:.5g}" pos="0 0 {h * 0.85:.5g}" {mat} mass="0.02" {OBJ}/>'
            f'<geom type="cylinder" size="{r * 0.5:.5g} {h * 0.03:.5g}" pos="0 0 {h:.5g}" rgba="{_f(rng.uniform(0, 1, 3))} 1" '
            f'mass="0.005" {OBJ}/>'
        )
        radius = r
    else:  # box
        bx, by, bz = rng.uniform(0.025, 0.05), rng.uniform(0.025, 0.05), rng.uniform(0.025, 0.06)
        geoms = f'<geom type="box" size="{bx:.5g} {by:.5g} {bz:.5g}" pos="0 0 {bz:.5g}" {mat} mass="{mass:.3g}" {fr} {OBJ}/>'
        radius, h = float(np.hypot(bx, by)), 2 * bz
    xml = (
        _body_open(name, np.asarray(pos, float) + [0, 0, 0.0005], yaw)
        + f'<freejoint name="{name}_free"/>'
        + geoms
    )
    xml += "</body>"
    assets = _material(name + "_mat", rgb, rng, metal=variant == "can")
    return SceneObject(
        name=name,
        family="movable",
        variant=variant,
        kind="free",
        body=name,
        xml=xml,
        assets=assets,
        pos=np.asarray(pos, float),
        yaw=yaw,
        radius=float(radius),
        height=float(h),
    )


def make_tap(rng, name: str, variant: str, rgb: np.ndarray, pos: np.ndarray, yaw: float) -> SceneObject:
    """A tap: a column with a spout and a handle on a vertical hinge; lever, paddle or cross handle."""
    r = rng.uniform(0.018, 0.03)
    z = rng.uniform(0.06, 0.12)
    length = rng.uniform(0.07, 0.11)
    metal = f'material="{name}_metal"'
    base = (
        _body_open(f"{name}_base", pos, yaw)
        + f'<geom type="cylinder" size="{r:.5g} {z / 2:.5g}" pos="0 0 {z / 2:.5g}" {metal} {SCENERY}/>'
        + f'<geom type="capsule" fromto="0 0 {z * 0.75:.5g} 0 {rng.uniform(0.06, 0.1):.5g} {z * 0.75:.5g}" '
        f'size="{r * 0.45:.5g}" {metal} {SCENERY}/>'
        + f'<geom type="cylinder" size="{r * 2.2:.5g} 0.004" pos="0 0 0.004" {metal} {SCENERY}/>'
    )
    hm = f'material="{name}_handle"'
    if variant == "lever":
        handle = f'<geom type="capsule" fromto="0 0 0.012 0 {-length:.5g} 0.018" size="{rng.uniform(0.007, 0.011):.4g}" {hm} {OBJ}/>'
    elif variant == "paddle":
        handle = (
            f'<geom type="box" size="{rng.uniform(0.008, 0.016):.4g} {length / 2:.5g} 0.005" pos="0 {-length / 2:.5g} 0.015" '
            f"{hm} {OBJ}/>"
        )
    else:  # cross: four short spokes with ball ends; the front spoke is the one to push
        length *= 0.7
        handle = "".join(
            f'<geom type="capsule" fromto="0 0 0.012 {length * np.sin(a):.5g} {-length * np.cos(a):.5g} 0.012" '
            f'size="0.007" {hm} {OBJ}/>'
            f'<geom type="sphere" size="0.011" pos="{length * np.sin(a):.5g} {-length * np.cos(a):.5g} 0.012" {hm} {OBJ}/>'
            for a in (0.0, np.pi / 2, np.pi, 3 * np.pi / 2)
        )
    lever = (
        f'<body name="{name}" pos="0 0 {z:.5g}">'
        f'<joint name="{name}_hinge" type="hinge" axis="0 0 1" range="-1.5 1.5" damping="0.08" frictionloss="0.02" '
        f'armature="0.002"/>'
        f'<geom type="cylinder" size="{r * 1.1:.5g} 0.01" pos="0 0 0.008" {hm} mass="0.05" {OBJ}/>'
        + handle
        + f'<site name="{name}_handle" pos="0 {-length * 0.92:.5g} 0.016" size="0.005"/>'
        "</body></body>"
    )
    assets = _material(f"{name}_metal", _shade(rgb, 0.5) + 0.4, rng, metal=True) + _material(
        f"{name}_handle", rgb, rng
    )
    return SceneObject(
        name=name,
        family="tap",
        variant=variant,
        kind="hinge",
        body=name,
        xml=base + lever,
        assets=assets,
        pos=np.asarray(pos, float),
        yaw=yaw,
        radius=float(length),
        height=float(z + 0.02),
        joint=f"{name}_hinge",
        handle_site=f"{name}_handle",
        exclude=[(f"{name}_base", name)],
    )


def make_distractor(rng, name: str, kind: str, rgb: np.ndarray, pos: np.ndarray, yaw: float) -> SceneObject:
    """An object that only furnishes the scene: a free book, block, fruit or jar, or a static plant pot."""
    mat = f'material="{name}_mat"'
    static = kind == "pot"
    if kind == "book":
        bx, by, bz = rng.uniform(0.05, 0.1), rng.uniform(0.07, 0.12), rng.uniform(0.008, 0.025)
        geoms = (
            f'<geom type="box" size="{bx:.4g} {by:.4g} {bz:.4g}" pos="0 0 {bz:.4g}" {mat} mass="0.3" {OBJ}/>'
        )
        radius, h = np.hypot(bx, by), 2 * bz
    elif kind == "block":
        b = rng.uniform(0.02, 0.045, 3)
        geoms = f'<geom type="box" size="{_f(b)}" pos="0 0 {b[2]:.4g}" {mat} mass="0.2" {OBJ}/>'
        radius, h = np.hypot(b[0], b[1]), 2 * b[2]
    elif kind == "fruit":
        r = rng.uniform(0.025, 0.045)
        geoms = f'<geom type="ellipsoid" size="{r:.4g} {r:.4g} {r * 0.8:.4g}" pos="0 0 {r * 0.8:.4g}" {mat} mass="0.15" {OBJ}/>'
        radius, h = r, 1.6 * r
    elif kind == "jar":
        r, hh = rng.uniform(0.03, 0.05), rng.uniform(0.03, 0.07)
        geoms = (
            f'<geom type="cylinder" size="{r:.4g} {hh:.4g}" pos="0 0 {hh:.4g}" {mat} mass="0.3" {OBJ}/>'
            f'<geom type="cylinder" size="{r * 1.02:.4g} 0.008" pos="0 0 {2 * hh:.4g}" rgba="{_f(rng.uniform(0, 1, 3))} 1" '
            f"{VISUAL}/>"
        )
        radius, h = r, 2 * hh
    else:  # pot with a ball of leaves, part of the scenery
        r, hh = rng.uniform(0.03, 0.05), rng.uniform(0.03, 0.05)
        geoms = (
            f'<geom type="cylinder" size="{r:.4g} {hh:.4g}" pos="0 0 {hh:.4g}" {mat} {SCENERY}/>'
            f'<geom type="sphere" size="{r * 1.4:.4g}" pos="0 0 {2 * hh + r:.4g}" rgba="{_f([0.1, rng.uniform(0.3, 0.6), 0.15])} 1" '
            f"{SCENERY}/>"
        )
        radius, h = r * 1.4, 2 * hh + 2.4 * r
    joint = "" if static else f'<freejoint name="{name}_free"/>'
    xml = _body_open(name, np.asarray(pos, float) + [0, 0, 0.0005], yaw) + joint + geoms + "</body>"
    return SceneObject(
        name=name,
        family="distractor",
        variant=kind,
        kind="static" if static else "free",
        body=name,
        xml=xml,
        assets=_material(name + "_mat", rgb, rng),
        pos=np.asarray(pos, float),
        yaw=yaw,
        radius=float(radius),
        height=float(h),
    )


BUILDERS = {
    "drawer": make_drawer,
    "lidbox": make_lidbox,
    "door": make_door,
    "movable": make_movable,
    "tap": make_tap,
}
