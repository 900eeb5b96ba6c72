"""Procedural indoor rooms for training and validating depth nets (never the shipped scenes).

:func:`room_doc` builds, from one integer seed, a scene document in the format of
docs/scenes.md: a box-shaped room (random width, depth and height; floor, ceiling and
four walls), furniture made of primitives (tables with legs, chairs with backs, cabinets,
crates, round tables, pillars, bins), glass (a partition across the room, or a glass-walled
inner room like the conference room of the paper), visual appearance per object (colour,
texture, roughness) and ceiling light panels, and the device (camera) pose. The same seed
always gives the same room; :func:`room_scene` parses it into a
:class:`mmfusion.world.scene.Scene`.

World frame (docs/scenes.md): x right, y forward, z up [m]; the room spans
x in [-W/2, W/2], y in [0, D], z in [0, H].
"""

from __future__ import annotations

import math

import numpy as np

from mmfusion.errors import InputError
from mmfusion.world.scene import Scene, parse_scene

ROOM_W_M = (3.0, 10.0)
ROOM_D_M = (3.0, 12.0)
ROOM_H_M = (2.4, 3.6)
"""Ranges of room width, depth and height [m]."""
DEVICE_Z_M = (1.0, 1.9)
"""Range of the device (eye) height above the floor [m]."""
DEVICE_CLEARANCE_M = 0.45
"""Horizontal distance kept between the device and any object [m]."""

WALL_MATERIALS = ("layered_drywall", "layered_drywall", "concrete")
FLOOR_MATERIALS = ("floorboard", "floorboard", "concrete", "wood")
CEILING_MATERIALS = ("ceiling_board", "ceiling_board", "layered_drywall", "concrete")
FURNITURE_MATERIALS = ("wood", "wood", "wood", "metal", "concrete")
TEXTURE_OF = {
    "wall": ("plaster", "plaster", "none", "concrete"),
    "floor": ("wood", "carpet", "carpet", "none", "tiles", "concrete"),
    "ceiling": ("plaster", "none", "tiles"),
    "wood": ("wood", "wood", "none"),
    "metal": ("none",),
    "concrete": ("concrete", "plaster", "none"),
}
"""Procedural textures (:data:`mmfusion.world.appearance.TEXTURES`) drawn per surface kind."""


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), 0x600D]))


def _colour(rng: np.random.Generator, kind: str) -> list[float]:
    """A plausible linear RGB base colour in [0, 1] for a surface kind."""
    if kind in ("wall", "ceiling"):
        v, s = rng.uniform(0.35, 0.9), rng.uniform(0.0, 0.35)
    elif kind == "floor":
        v, s = rng.uniform(0.2, 0.75), rng.uniform(0.1, 0.7)
    else:
        v, s = rng.uniform(0.15, 0.9), rng.uniform(0.0, 0.9)
    h = rng.uniform(0.0, 1.0)
    # HSV -> RGB
    i = int(h * 6.0) % 6
    f = h * 6.0 - int(h * 6.0)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    rgb = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)][i]
    return [round(float(c) ** 2.2, 4) for c in rgb]  # sRGB-ish value -> linear


def _appearance(rng: np.random.Generator, kind: str, material: str) -> dict:
    key = kind if kind in ("wall", "floor", "ceiling") else material
    textures = TEXTURE_OF.get(key, ("none",))
    rough_lo, rough_hi = (0.05, 0.3) if material == "metal" else (0.3, 1.0)
    return {
        "color": _colour(rng, kind),
        "texture": str(textures[rng.integers(len(textures))]),
        "roughness": round(float(rng.uniform(rough_lo, rough_hi)), 3),
        "texture_scale_m": round(float(rng.uniform(0.5, 3.0)), 3),
    }


class _Room:
    """Accumulates the objects of one room."""

    def __init__(self, rng: np.random.Generator, w: float, d: float, h: float):
        self.rng, self.w, self.d, self.h = rng, w, d, h
        self.objects: list[dict] = []
        self.footprints: list[tuple[float, float, float]] = []  # (x, y, radius) on the floor
        self.panes: list[tuple[float, float, float, float]] = []  # glass (x0, y0, x1, y1)

    def add(self, kind: str, size, center, label: str, material: str, rz: float = 0.0,
            rx: float = 0.0, appearance: dict | None = None) -> None:
        obj = {
            "kind": kind,
            "label": label,
            "material": material,
            "size": [round(float(s), 4) for s in size],
            "center": [round(float(c), 4) for c in center],
            "rotation_deg": [round(float(rx), 3), 0.0, round(float(rz), 3)],
        }
        if material == "glass":  # a vertical pane: keep the device away from it
            c, s = math.cos(math.radians(rz)), math.sin(math.radians(rz))
            hw = float(size[0]) / 2
            x, y = center[0], center[1]
            self.panes.append((x - c * hw, y - s * hw, x + c * hw, y + s * hw))
        if appearance is not None:
            obj["appearance"] = appearance
        elif material != "glass":
            obj["appearance"] = _appearance(self.rng, label, material)
        self.objects.append(obj)

    def free_spot(self, radius: float, tries: int = 30, margin: float = 0.05):
        """A floor point (x, y) whose disk of ``radius`` is inside the room and clear."""
        for _ in range(tries):
            x = self.rng.uniform(-self.w / 2 + radius + margin, self.w / 2 - radius - margin)
            y = self.rng.uniform(radius + margin, self.d - radius - margin)
            if all(math.hypot(x - fx, y - fy) > radius + fr for fx, fy, fr in self.footprints):
                return x, y
        return None


def _shell(room: _Room) -> None:
    rng, w, d, h = room.rng, room.w, room.d, room.h
    wall_mat = str(rng.choice(WALL_MATERIALS))
    wall_app = _appearance(rng, "wall", wall_mat)
    room.add("rectangle", [w, d], [0, d / 2, 0], "floor", str(rng.choice(FLOOR_MATERIALS)), rx=90)
    room.add("rectangle", [w, d], [0, d / 2, h], "ceiling", str(rng.choice(CEILING_MATERIALS)), rx=90)
    accent = rng.random() < 0.3  # one wall in another colour
    for i, (size, center, rz) in enumerate((
        ([w, h], [0, d, h / 2], 0.0), ([w, h], [0, 0, h / 2], 0.0),
        ([d, h], [-w / 2, d / 2, h / 2], 90.0), ([d, h], [w / 2, d / 2, h / 2], 90.0),
    )):
        app = _appearance(rng, "wall", wall_mat) if accent and i == 0 else wall_app
        room.add("rectangle", size, center, "wall", wall_mat, rz=rz, appearance=app)


def _rotated(cx: float, cy: float, yaw_deg: float, dx: float, dy: float) -> tuple[float, float]:
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return cx + c * dx - s * dy, cy + s * dx + c * dy


def _table(room: _Room, x: float, y: float, yaw: float) -> None:
    rng = room.rng
    lx, ly = rng.uniform(0.8, 2.4), rng.uniform(0.6, 1.2)
    top_h, th = rng.uniform(0.68, 0.78), rng.uniform(0.03, 0.06)
    mat = str(rng.choice(FURNITURE_MATERIALS[:4]))
    app = _appearance(rng, "table", mat)
    room.add("box", [lx, ly, th], [x, y, top_h - th / 2], "table", mat, rz=yaw, appearance=app)
    leg = rng.uniform(0.04, 0.08)
    leg_app = app if rng.random() < 0.6 else _appearance(rng, "table", "metal")
    for sx in (-1, 1):
        for sy in (-1, 1):
            px, py = _rotated(x, y, yaw, sx * (lx / 2 - leg), sy * (ly / 2 - leg))
            room.add("box", [leg, leg, top_h - th], [px, py, (top_h - th) / 2], "table",
                     mat, rz=yaw, appearance=leg_app)


def _chair(room: _Room, x: float, y: float, yaw: float) -> None:
    rng = room.rng
    s, seat_h = rng.uniform(0.4, 0.55), rng.uniform(0.42, 0.5)
    mat = str(rng.choice(FURNITURE_MATERIALS[:4]))
    app = _appearance(rng, "chair", mat)
    room.add("box", [s, s, 0.06], [x, y, seat_h], "chair", mat, rz=yaw, appearance=app)
    back_h = rng.uniform(0.35, 0.6)
    bx, by = _rotated(x, y, yaw, 0.0, s / 2 - 0.03)
    room.add("box", [s, 0.05, back_h], [bx, by, seat_h + 0.03 + back_h / 2], "chair", mat,
             rz=yaw, appearance=app)
    if rng.random() < 0.5:  # four legs, else one central column
        for sx in (-1, 1):
            for sy in (-1, 1):
                px, py = _rotated(x, y, yaw, sx * (s / 2 - 0.03), sy * (s / 2 - 0.03))
                room.add("box", [0.04, 0.04, seat_h - 0.03], [px, py, (seat_h - 0.03) / 2], "chair",
                         mat, rz=yaw, appearance=app)
    else:
        room.add("cylinder", [0.03, seat_h - 0.03], [x, y, (seat_h - 0.03) / 2], "chair", "metal")


def _furniture(room: _Room) -> None:
    rng, h = room.rng, room.h
    n = int(rng.integers(0, 12))
    for _ in range(n):
        kind = rng.choice(["table", "chair", "chair", "cabinet", "crate", "round_table", "pillar",
                           "bin", "shelf"])
        yaw = float(rng.choice([0.0, 90.0, rng.uniform(-180, 180)]))
        if kind == "table":
            spot = room.free_spot(1.1)
            if spot:
                _table(room, *spot, yaw)
                room.footprints.append((*spot, 0.9))
                for _ in range(int(rng.integers(0, 5))):  # chairs around it
                    a = rng.uniform(0, 2 * math.pi)
                    cx, cy = spot[0] + 1.0 * math.cos(a), spot[1] + 1.0 * math.sin(a)
                    if abs(cx) < room.w / 2 - 0.35 and 0.35 < cy < room.d - 0.35:
                        _chair(room, cx, cy, math.degrees(a) + 90.0)
                        room.footprints.append((cx, cy, 0.35))
        elif kind == "chair":
            spot = room.free_spot(0.35)
            if spot:
                _chair(room, *spot, yaw)
                room.footprints.append((*spot, 0.35))
        elif kind in ("cabinet", "shelf"):
            # against a wall
            sx, sy = rng.uniform(0.5, 2.0), rng.uniform(0.3, 0.6)
            sz = rng.uniform(0.8, 1.2) if kind == "cabinet" else rng.uniform(1.6, min(2.3, h - 0.1))
            wall = int(rng.integers(4))
            along = rng.uniform(-0.5, 0.5)
            if wall in (0, 1):
                x = along * max(room.w - sx, 0.0)
                y = room.d - sy / 2 - 0.01 if wall == 0 else sy / 2 + 0.01
                rz = 0.0
            else:
                y = room.d / 2 + along * max(room.d - sx, 0.0)
                x = (-1 if wall == 2 else 1) * (room.w / 2 - sy / 2 - 0.01)
                rz = 90.0
            mat = str(rng.choice(FURNITURE_MATERIALS))
            room.add("box", [sx, sy, sz], [x, y, sz / 2], kind, mat, rz=rz)
            room.footprints.append((x, y, max(sx, sy) / 2))
        elif kind == "crate":
            s = rng.uniform(0.25, 1.0, size=3)
            spot = room.free_spot(float(np.hypot(s[0], s[1])) / 2)
            if spot:
                room.add("box", s, [*spot, s[2] / 2], "box", str(rng.choice(FURNITURE_MATERIALS)), rz=yaw)
                room.footprints.append((*spot, float(np.hypot(s[0], s[1])) / 2))
        elif kind == "round_table":
            r = rng.uniform(0.35, 0.7)
            spot = room.free_spot(r)
            if spot:
                mat = str(rng.choice(FURNITURE_MATERIALS[:4]))
                top = rng.uniform(0.65, 1.05)
                room.add("cylinder", [r, 0.04], [*spot, top - 0.02], "table", mat)
                room.add("cylinder", [0.05, top - 0.04], [*spot, (top - 0.04) / 2], "table", mat)
                room.footprints.append((*spot, r))
        elif kind == "pillar":
            r = rng.uniform(0.12, 0.4)
            spot = room.free_spot(r)
            if spot:
                room.add("cylinder", [r, h], [*spot, h / 2], "pillar", str(rng.choice(("concrete", "metal"))))
                room.footprints.append((*spot, r))
        else:  # bin / stool
            r, hh = rng.uniform(0.12, 0.3), rng.uniform(0.3, 0.8)
            spot = room.free_spot(r)
            if spot:
                room.add("cylinder", [r, hh], [*spot, hh / 2], "bin", str(rng.choice(FURNITURE_MATERIALS)))
                room.footprints.append((*spot, r))


def _glass(room: _Room) -> None:
    """A glass partition across the room or a glass-walled inner room (p = 0.35 each)."""
    rng, w, d, h = room.rng, room.w, room.d, room.h
    u = rng.random()
    if u < 0.35 and d > 3.0:
        y = rng.uniform(0.3, 0.7) * d
        if rng.random() < 0.5:  # full width, maybe in panes with a door gap
            gap = rng.uniform(0.8, 1.2) if rng.random() < 0.5 else 0.0
            gx = rng.uniform(-w / 2 + gap + 0.2, w / 2 - gap - 0.2) if gap else w / 2
            left, right = gx - gap / 2 + w / 2, w / 2 - gx - gap / 2
            for span, cx in ((left, -w / 2 + left / 2), (right, w / 2 - right / 2)):
                if span > 0.05:
                    room.add("rectangle", [span, h], [cx, y, h / 2], "glass", "glass")
        else:  # a free-standing pane
            pw, ph = rng.uniform(1.0, min(4.0, w)), rng.uniform(1.2, h)
            cx = rng.uniform(-w / 2 + pw / 2, w / 2 - pw / 2)
            room.add("rectangle", [pw, ph], [cx, y, ph / 2], "glass", "glass")
    elif u < 0.7 and w > 4.0 and d > 4.0:
        iw, idp = rng.uniform(2.0, w - 1.5), rng.uniform(2.0, d - 1.8)
        x0 = rng.uniform(-w / 2 + 0.6, w / 2 - 0.6 - iw)
        y0 = rng.uniform(1.2, d - 0.5 - idp)
        x1, y1 = x0 + iw, y0 + idp
        door = rng.uniform(0.8, 1.1)
        dx = rng.uniform(x0 + door / 2 + 0.1, x1 - door / 2 - 0.1)
        for span, cx in ((dx - door / 2 - x0, (x0 + dx - door / 2) / 2),
                         (x1 - dx - door / 2, (x1 + dx + door / 2) / 2)):
            room.add("rectangle", [span, h], [cx, y0, h / 2], "glass", "glass")
        room.add("rectangle", [iw, h], [(x0 + x1) / 2, y1, h / 2], "glass", "glass")
        room.add("rectangle", [idp, h], [x0, (y0 + y1) / 2, h / 2], "glass", "glass", rz=90)
        room.add("rectangle", [idp, h], [x1, (y0 + y1) / 2, h / 2], "glass", "glass", rz=90)
        room.inner = (x0, y0, x1, y1, dx)


def _lights(rng: np.random.Generator, w: float, d: float, h: float) -> list[dict]:
    """Ceiling panels on a jittered grid (random size, luminance, colour temperature) and,
    in 30 % of the rooms, a bright window on a wall (docs/scenes.md ``[[lights]]``)."""
    nx = max(1, int(round(w / rng.uniform(2.0, 4.0))))
    ny = max(1, int(round(d / rng.uniform(2.0, 4.0))))
    size = [round(float(rng.uniform(0.4, 1.2)), 3), round(float(rng.uniform(0.4, 1.2)), 3)]
    radiance = round(float(rng.uniform(1000.0, 6000.0)), 1)
    colour = [1.0, round(float(rng.uniform(0.85, 1.0)), 3), round(float(rng.uniform(0.7, 1.0)), 3)]
    lights = []
    for i in range(nx):
        for j in range(ny):
            if rng.random() < 0.15:
                continue
            x = -w / 2 + (i + 0.5) * w / nx + rng.uniform(-0.2, 0.2)
            y = (j + 0.5) * d / ny + rng.uniform(-0.2, 0.2)
            lights.append({"kind": "panel", "center": [round(x, 3), round(y, 3), round(h - 0.01, 3)],
                           "size": size, "radiance": radiance, "color": colour})
    if not lights:
        lights.append({"kind": "panel", "center": [0.0, round(d / 2, 3), round(h - 0.01, 3)],
                       "size": size, "radiance": radiance, "color": colour})
    if rng.random() < 0.3:
        ww, wh = float(rng.uniform(0.8, min(3.0, w - 0.4))), float(rng.uniform(0.8, h - 1.0))
        cz = float(rng.uniform(0.8 + wh / 2, h - 0.1 - wh / 2))
        if rng.random() < 0.5:  # on the back or front wall
            y = d - 0.02 if rng.random() < 0.5 else 0.02
            cx = round(float(rng.uniform(-w / 2 + ww / 2, w / 2 - ww / 2)), 3)
            center, rot = [cx, y, cz], [0.0, 0.0, 0.0]
        else:
            ww = min(ww, d - 0.4)
            x = w / 2 - 0.02 if rng.random() < 0.5 else -w / 2 + 0.02
            center = [x, round(float(rng.uniform(ww / 2, d - ww / 2)), 3), cz]
            rot = [0.0, 0.0, 90.0]
        lights.append({"kind": "window", "center": [round(c, 3) for c in center],
                       "size": [round(ww, 3), round(wh, 3)], "rotation_deg": rot,
                       "radiance": round(float(rng.uniform(300.0, 2500.0)), 1),
                       "color": [round(float(rng.uniform(0.8, 1.0)), 3), 1.0,
                                 round(float(rng.uniform(1.0, 1.2)), 3)]})
    return lights


def _segment_distance(x: float, y: float, x0: float, y0: float, x1: float, y1: float) -> float:
    """Distance [m] of the point (x, y) from the segment (x0, y0)-(x1, y1)."""
    dx, dy = x1 - x0, y1 - y0
    t = ((x - x0) * dx + (y - y0) * dy) / max(dx * dx + dy * dy, 1e-12)
    t = min(1.0, max(0.0, t))
    return math.hypot(x - x0 - t * dx, y - y0 - t * dy)


ROOMS_VERSION = 2
"""Version of the procedural generator. 2 turns the device toward the room's centre in
75 % of the candidate poses, as the comment in :func:`_device` says. 1 (the data of the
shipped ``roomdepth`` weights) had a sign error there and turned those poses *away* from
the centre, toward the nearest wall behind the device; every other draw is the same."""
ROOMS_VERSIONS = (1, 2)
"""The generator versions :func:`room_doc` can build."""


def _device(room: _Room, version: int = ROOMS_VERSION) -> dict:
    rng = room.rng
    for _ in range(200):
        x = rng.uniform(-room.w / 2 + 0.3, room.w / 2 - 0.3)
        y = rng.uniform(0.3, room.d - 0.3)
        if (all(math.hypot(x - fx, y - fy) > fr + DEVICE_CLEARANCE_M for fx, fy, fr in room.footprints)
                and all(_segment_distance(x, y, *p) > DEVICE_CLEARANCE_M for p in room.panes)):
            break
    # look roughly into the room (toward its centre) most of the time. The device looks
    # along (-sin yaw, cos yaw) (+yaw turns left from +y, :func:`device_rotation`), so the
    # yaw toward the centre is the centre's bearing atan2(dy, dx) minus 90 deg
    if version >= 2:
        to_centre = math.degrees(math.atan2(room.d / 2 - y, 0.0 - x))
    else:  # version 1: the bearing of the device seen from the centre (180 deg off)
        to_centre = math.degrees(math.atan2(-(room.d / 2 - y), -(0.0 - x)))
    yaw = to_centre - 90.0 + rng.normal(0.0, 50.0) if rng.random() < 0.75 else rng.uniform(-180, 180)
    return {
        "position": [round(float(x), 4), round(float(y), 4), round(float(rng.uniform(*DEVICE_Z_M)), 4)],
        "yaw_deg": round(float((yaw + 180.0) % 360.0 - 180.0), 3),
        "pitch_deg": round(float(rng.uniform(-25.0, 10.0)), 3),
        "roll_deg": round(float(rng.normal(0.0, 2.0)), 3),
    }


def room_doc(seed: int, version: int = ROOMS_VERSION) -> dict:
    """The scene document (docs/scenes.md format) of procedural room ``seed``.

    Of :data:`VIEW_CANDIDATES` random device poses, the one that sees farthest (largest
    median opaque depth on a coarse ray-cast grid) is kept with probability 0.8, so most
    views look into the room rather than at a wall from up close, as hand-held captures do.
    """
    rng = _rng(seed)
    w, d, h = (float(rng.uniform(*r)) for r in (ROOM_W_M, ROOM_D_M, ROOM_H_M))
    room = _Room(rng, w, d, h)
    _shell(room)
    _glass(room)
    _furniture(room)
    if hasattr(room, "inner") and rng.random() < 0.7:  # furnish the glass room, as in the paper
        x0, y0, x1, y1, _ = room.inner
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        _table(room, cx, cy, 90.0 if (y1 - y0) > (x1 - x0) else 0.0)
    doc = {
        "name": f"procedural-{int(seed)}",
        "description": f"procedural room, seed {int(seed)} ({w:.1f} x {d:.1f} x {h:.1f} m)",
        "objects": room.objects,
    }
    check_version(version)
    devices = [_device(room, version) for _ in range(VIEW_CANDIDATES)]
    pick = int(rng.integers(VIEW_CANDIDATES))
    if rng.random() < 0.8:
        pick = int(np.argmax([_median_depth({**doc, "device": dev}) for dev in devices]))
    doc["device"] = devices[pick]
    doc["lights"] = _lights(rng, w, d, h)
    return doc


VIEW_CANDIDATES = 6
"""Device poses drawn per room; see :func:`room_doc`."""


def _median_depth(doc: dict) -> float:
    """Median opaque depth [m] seen from ``doc``'s device on a 32 x 18 ray grid."""
    from mmfusion.world.camera import Camera
    from mmfusion.world.ground_truth import render_ground_truth

    bare = {**doc, "objects": [{k: v for k, v in o.items() if k != "appearance"}
                               for o in doc["objects"] if o["material"] != "glass"]}
    gt = render_ground_truth(parse_scene(bare).geometry(), Camera.from_fov(100.0, 16 / 9, 32, 18),
                             [0.0, 0.0, 0.0])
    return float(np.nanmedian(gt.depth_m))


def room_scene(seed: int, version: int = ROOMS_VERSION) -> Scene:
    """Procedural room ``seed`` (generator ``version``) parsed into a :class:`Scene`."""
    return parse_scene(room_doc(seed, version), source=f"procedural-{int(seed)}")


def check_version(version, field: str = "--rooms-version") -> None:
    """Refuse a generator version not in :data:`ROOMS_VERSIONS`."""
    if version not in ROOMS_VERSIONS or isinstance(version, bool):
        raise InputError(field, f"must be one of {ROOMS_VERSIONS} (the procedural generator's version), "
                                f"got {version!r}")


def opaque_scene(scene: Scene) -> Scene:
    """The scene without its see-through objects (material ``glass``): what an RGB-D
    sensor's depth records, the training target of depth nets."""
    from dataclasses import replace

    kept = tuple(o for o in scene.objects if o.material != "glass")
    return replace(scene, objects=kept)
