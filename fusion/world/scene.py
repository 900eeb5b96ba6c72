"""Scene specs: the documented TOML format of datasets/scenes (see docs/scenes.md).

A scene file holds the scene (``name``, ``description``, ``[parameters]``, ``[device]``,
``[[objects]]``) and may also hold run-config tables (``[radio]``, ``[array]``, ...; see
:mod:`mmfusion.config`). Coordinates are in the world frame, which is the paper's frame
(x right, y forward, z up, metres). A numeric field may instead name a parameter
(``center = [0.0, "distance_m", 0.0]``), optionally negated (``"-distance_m"``) or scaled
(``"2.6*distance_m"``), so that
``--set scene.distance_m=3`` moves the object.

Besides the primitives, an object may be a triangle mesh: ``kind = "mesh"`` reads a PLY
or OBJ file, ``kind = "xml"`` a Mitsuba 3 XML scene whose every shape becomes one mesh
object (:mod:`mmfusion.world.geometry.mesh_io`, :mod:`mmfusion.world.geometry.mitsuba_xml`). Files
are read, and their materials checked, when the scene is parsed, so a bad file stops a
run before anything is computed or written; ground truth and every channel source then
use the same triangles (:class:`mmfusion.world.geometry.mesh.MeshPrimitive`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from mmfusion.constants import PRIMITIVE_KINDS
from mmfusion.errors import InputError
from mmfusion.world.appearance import Appearance, Light, parse_appearance, parse_lights
from mmfusion.world.frames import PAPER_TO_CAMERA
from mmfusion.world.rotations import device_rotation, object_rotation

SCENE_KEYS = {"name", "description", "parameters", "device", "objects", "lights"}
DEVICE_KEYS = {"position", "yaw_deg", "pitch_deg", "roll_deg"}
MAX_NAME_LEN = 100
MAX_ABS_VALUE = 1e4
"""Largest magnitude of any number in a scene (coordinates and sizes [m], angles [deg],
scale factors, parameters): a scene is at most 10 km across."""
MIN_SIZE_M = 1e-4
"""Smallest size of a primitive [m]."""
"""Longest scene name [characters] (it is a folder name, see :func:`check_scene_name`)."""
OBJECT_KEYS = {"kind", "size", "center", "rotation_deg", "material", "label", "appearance"}
MESH_KEYS = {"kind", "file", "center", "rotation_deg", "scale", "material", "label", "appearance"}
XML_KEYS = {"kind", "file", "center", "rotation_deg", "scale", "materials", "labels", "material",
            "appearance"}
SIZE_LEN = {"rectangle": 2, "box": 3, "cylinder": 2}
OBJECT_KINDS: tuple[str, ...] = (*PRIMITIVE_KINDS, "mesh", "xml")
XML_MATERIAL_PREFIXES = ("mat-", "itu_")
"""Prefixes stripped from a bsdf id to find its material ("mat-itu_concrete" -> concrete)."""
ITU_ALIASES = {"plasterboard": "layered_drywall"}
"""Sionna ITU material types whose mmfusion name differs."""


@dataclass(frozen=True)
class SceneObject:
    """One primitive or mesh, resolved to numbers, in the world frame.

    Attributes:
        kind: ``rectangle`` (size w, h; spans local x-z, normal local y), ``box``
            (sx, sy, sz), ``cylinder`` (radius, height; axis local z), or ``mesh`` (a
            PLY/OBJ file, or one shape of a Mitsuba XML scene).
        size: sizes [m] (empty for a mesh).
        center: ``[3]`` centre, world frame [m] (for a mesh: the translation).
        rotation_deg: (rx, ry, rz) [deg], R = Rz Ry Rx, local -> world.
        material: material name (fusion/world/materials.py).
        label: semantic label, e.g. ``wall``, ``glass``, ``pillar``.
        file: absolute path of the mesh or XML file ("" for a primitive).
        part: id of the XML shape ("" otherwise).
        scale: per-axis scale of a mesh's own coordinates [1].
        vertices: ``[V, 3] float64`` mesh coordinates as read (the XML shape's own
            ``to_world`` applied); world = R (scale * v) + center. ``None`` for primitives.
        faces: ``[F, 3] int64`` triangles of ``vertices``.
        appearance: how the camera sees it (:mod:`mmfusion.world.appearance`; ``None``:
            the default of ``material``).
    """

    kind: str
    size: tuple[float, ...]
    center: tuple[float, float, float]
    rotation_deg: tuple[float, float, float]
    material: str
    label: str
    file: str = ""
    part: str = ""
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    vertices: np.ndarray | None = field(default=None, compare=False, repr=False)
    faces: np.ndarray | None = field(default=None, compare=False, repr=False)
    appearance: Appearance | None = None

    def world_vertices(self) -> np.ndarray:
        """``[V, 3]`` mesh vertices in the world frame [m]: R (scale * v) + center."""
        rot = object_rotation(self.rotation_deg)
        return (np.asarray(self.vertices) * np.asarray(self.scale)) @ rot.T + np.asarray(self.center)


@dataclass(frozen=True)
class Device:
    """Device (camera + array) pose in the world frame: position [m], angles [deg]."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_deg: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0

    @property
    def rotation(self) -> np.ndarray:
        """Device (paper-frame axes) -> world rotation."""
        return device_rotation(self.yaw_deg, self.pitch_deg, self.roll_deg)

    @property
    def up_camera(self) -> np.ndarray:
        """``[3]`` unit vector of world up (+z) in the camera frame (x right, y down,
        z forward): what a headset's IMU reports as minus gravity."""
        from mmfusion.world.frames import paper_to_camera

        return paper_to_camera(self.rotation.T @ np.array([0.0, 0.0, 1.0]))


@dataclass(frozen=True)
class Scene:
    """A parsed, validated scene.

    Attributes:
        name, description: identification.
        parameters: resolved numeric parameters.
        device: pose of the device.
        objects: the primitives.
        carrier_hz: carrier the materials are evaluated at (set by the pipeline).
        source_file: where it came from (``None`` for built-in dicts).
        raw: the parsed TOML document (to write the resolved config back).
        lights: the ``[[lights]]`` (:mod:`mmfusion.world.appearance`); ``None`` when the
            file has none (the renderer then places default ceiling panels).
    """

    name: str
    description: str
    parameters: dict
    device: Device
    objects: tuple[SceneObject, ...]
    carrier_hz: float = 60e9
    source_file: str | None = None
    raw: dict = field(default_factory=dict, compare=False, repr=False)
    lights: tuple[Light, ...] | None = None

    # --- frames -------------------------------------------------------------------
    @cached_property
    def _world_to_camera(self) -> np.ndarray:
        return PAPER_TO_CAMERA @ self.device.rotation.T

    def world_to_camera_dirs(self, v) -> np.ndarray:
        """Rotate world-frame vectors ``[..., 3]`` into the camera frame."""
        return np.asarray(v, dtype=float) @ self._world_to_camera.T

    def camera_to_world_dirs(self, v) -> np.ndarray:
        """Rotate camera-frame vectors ``[..., 3]`` into the world frame."""
        return np.asarray(v, dtype=float) @ self._world_to_camera

    def world_to_camera_points(self, p) -> np.ndarray:
        """World points ``[..., 3]`` [m] -> camera frame (origin at the camera centre)."""
        return self.world_to_camera_dirs(np.asarray(p, dtype=float) - self.device.position)

    def camera_to_world_points(self, p) -> np.ndarray:
        """Camera-frame points ``[..., 3]`` [m] -> world frame."""
        return self.camera_to_world_dirs(p) + np.asarray(self.device.position)

    # --- geometry -----------------------------------------------------------------
    def geometry(self):
        """The scene's primitives in the camera frame (:class:`SceneGeometry`)."""
        return self._geometry

    @cached_property
    def _geometry(self):
        from mmfusion.world.geometry.mesh import MeshPrimitive
        from mmfusion.world.geometry.primitives import SceneGeometry, make_primitive
        from mmfusion.world.materials import get_material

        prims = []
        for i, obj in enumerate(self.objects):
            mat = get_material(obj.material, self.carrier_hz)
            if obj.kind == "mesh":
                verts = self.world_to_camera_points(obj.world_vertices())
                name = Path(obj.file).name + (f"#{obj.part}" if obj.part else "")
                prims.append(MeshPrimitive(verts, obj.faces, mat, obj.label, i, name))
                continue
            center = self.world_to_camera_points(obj.center)
            axes = self._world_to_camera @ object_rotation(obj.rotation_deg)
            prims.append(make_primitive(obj.kind, obj.size, center, axes, mat, obj.label, i))
        return SceneGeometry(prims)

    @property
    def labels(self) -> tuple[str, ...]:
        """Label of each object, indexed by object id."""
        return tuple(o.label for o in self.objects)

    def with_carrier(self, carrier_hz: float) -> Scene:
        return replace(self, carrier_hz=float(carrier_hz))


def parse_scene(doc: dict, source: str = "scene", overrides: dict | None = None,
                base_dir: Path | str | None = None) -> Scene:
    """Validate a scene document (a parsed TOML dict) into a :class:`Scene`.

    ``overrides`` replaces parameter values (from ``--set scene.<name>=<value>``).
    Relative mesh/XML ``file`` paths are taken from ``base_dir`` (default: the folder of
    ``source`` when that is a file, else the working directory); ``Scene.raw`` holds them
    made absolute, so the ``config.toml`` written with a run repeats it from anywhere.
    """
    params = _parse_parameters(doc.get("parameters", {}), overrides or {})
    if not isinstance(doc.get("name", ""), str) or not doc.get("name"):
        raise InputError("scene.name", "must be a non-empty string")
    check_scene_name(doc["name"])
    desc = doc.get("description", "")
    if not isinstance(desc, str):
        raise InputError("scene.description", "must be a string")
    dev = doc.get("device", {})
    if not isinstance(dev, dict):
        raise InputError("scene.device", "must be a table")
    _unknown(dev, DEVICE_KEYS, "scene.device")
    device = Device(
        position=_vec(dev.get("position", [0.0, 0.0, 0.0]), 3, "scene.device.position", params),
        yaw_deg=_num(dev.get("yaw_deg", 0.0), "scene.device.yaw_deg", params),
        pitch_deg=_num(dev.get("pitch_deg", 0.0), "scene.device.pitch_deg", params),
        roll_deg=_num(dev.get("roll_deg", 0.0), "scene.device.roll_deg", params),
    )
    objs_raw = doc.get("objects", [])
    if not isinstance(objs_raw, list) or not objs_raw:
        raise InputError("scene.objects", "must be a non-empty array of tables ([[objects]])")
    if base_dir is None:
        base_dir = Path(source).parent if Path(source).is_file() else Path.cwd()
    objects: list[SceneObject] = []
    raw_objs = []
    for i, o in enumerate(objs_raw):
        if isinstance(o, dict) and o.get("kind") in ("mesh", "xml"):
            parsed = _parse_mesh_object(o, i, params, Path(base_dir))
            raw_objs.append({**o, "file": parsed[0].file})
        else:
            parsed = [_parse_object(o, i, params)]
            raw_objs.append(o)
        objects.extend(parsed)
    return Scene(
        name=doc["name"],
        description=desc,
        parameters=params,
        device=device,
        objects=tuple(objects),
        source_file=source,
        raw={**doc, "objects": raw_objs},
        lights=parse_lights(doc.get("lights"), lambda v, f: _num(v, f, params)),
    )


def check_scene_name(name: str) -> str:
    """Refuse a scene ``name`` that is not a safe folder name (it is the default output
    folder ``results/<name>``): at most :data:`MAX_NAME_LEN` printable characters, no
    ``/``, ``\\`` or ``:``, not ``.``/``..``, not starting with ``.``, ``-`` or a space."""
    if (len(name) > MAX_NAME_LEN or not name.isprintable() or any(c in name for c in "/\\:")
            or name in (".", "..") or name[0] in ".- " or name[-1] == " "):
        raise InputError(
            "scene.name",
            f"must be a plain folder name (it names results/<name>): at most {MAX_NAME_LEN} "
            f"printable characters without / \\ : and not starting with '.', '-' or a space; "
            f"got {name!r}",
        )
    return name


def _parse_parameters(raw, overrides: dict) -> dict:
    if not isinstance(raw, dict):
        raise InputError("scene.parameters", "must be a table of numbers")
    out = {}
    for key, val in raw.items():
        out[key] = _finite(val, f"scene.parameters.{key}")
    for key, val in overrides.items():
        if key not in out:
            known = ", ".join(sorted(out)) or "none"
            raise InputError(f"scene.{key}", f"unknown scene parameter (known: {known})")
        out[key] = _finite(val, f"scene.{key}")
    for key, val in out.items():
        if key.endswith("_m") and val <= 0:
            raise InputError(f"scene.{key}", f"is a length and must be > 0, got {val}")
    return out


def _parse_object(o, i: int, params: dict) -> SceneObject:
    where = f"scene.objects[{i}]"
    if not isinstance(o, dict):
        raise InputError(where, "must be a table")
    _unknown(o, OBJECT_KEYS, where)
    kind = o.get("kind")
    if kind not in PRIMITIVE_KINDS:
        raise InputError(f"{where}.kind", f"must be one of {', '.join(OBJECT_KINDS)}, got {kind!r}")
    size = _vec(o.get("size"), SIZE_LEN[kind], f"{where}.size", params)
    if any(s < MIN_SIZE_M for s in size):
        raise InputError(f"{where}.size", f"lengths must be >= {MIN_SIZE_M:g} m, got {list(size)}")
    material = o.get("material")
    if not isinstance(material, str) or not material:
        raise InputError(f"{where}.material", "must be a material name (string)")
    material = _material_name(material, f"{where}.material")  # known; named by its field path
    label = o.get("label", material)
    if not isinstance(label, str) or not label:
        raise InputError(f"{where}.label", "must be a non-empty string")
    return SceneObject(
        kind=kind,
        size=size,
        center=_vec(o.get("center", [0.0, 0.0, 0.0]), 3, f"{where}.center", params),
        rotation_deg=_vec(o.get("rotation_deg", [0.0, 0.0, 0.0]), 3, f"{where}.rotation_deg", params),
        material=material,
        label=label,
        appearance=parse_appearance(o.get("appearance"), material, f"{where}.appearance"),
    )


def _parse_mesh_object(o: dict, i: int, params: dict, base_dir: Path) -> list[SceneObject]:
    """A ``mesh`` object (one SceneObject) or an ``xml`` object (one per XML shape)."""
    from mmfusion.world.geometry.mesh_io import read_mesh_file, resolve_path
    from mmfusion.world.geometry.mitsuba_xml import read_mitsuba_xml

    where = f"scene.objects[{i}]"
    kind = o["kind"]
    _unknown(o, MESH_KEYS if kind == "mesh" else XML_KEYS, where)
    if "file" not in o:
        raise InputError(f"{where}.file", f"a {kind} object needs a file")
    path = resolve_path(o["file"], base_dir, f"{where}.file")
    pose = dict(
        center=_vec(o.get("center", [0.0, 0.0, 0.0]), 3, f"{where}.center", params),
        rotation_deg=_vec(o.get("rotation_deg", [0.0, 0.0, 0.0]), 3, f"{where}.rotation_deg", params),
        scale=_scale(o.get("scale", 1.0), f"{where}.scale", params),
        file=str(path),
    )
    if kind == "mesh":
        if path.suffix.lower() not in (".ply", ".obj"):
            raise InputError(f"{where}.file", f"{path}: a mesh file is .ply or .obj")
        material = _material_name(o.get("material"), f"{where}.material")
        label = o.get("label", material)
        if not isinstance(label, str) or not label:
            raise InputError(f"{where}.label", "must be a non-empty string")
        v, f = read_mesh_file(path, f"{where}.file")
        look = parse_appearance(o.get("appearance"), material, f"{where}.appearance")
        return [SceneObject("mesh", (), material=material, label=label, vertices=_ro(v),
                            faces=_ro(f), appearance=look, **pose)]
    if path.suffix.lower() != ".xml":
        raise InputError(f"{where}.file", f"{path}: a Mitsuba scene file is .xml")
    table = o.get("materials", {})
    labels = o.get("labels", {})
    for key, tab in (("materials", table), ("labels", labels)):
        if not isinstance(tab, dict) or not all(isinstance(v, str) and v for v in tab.values()):
            raise InputError(f"{where}.{key}", "must be a table of id = \"name\" strings")
    for key, val in table.items():
        _material_name(val, f"{where}.materials.{key}")
    fallback = None
    if "material" in o:
        fallback = _material_name(o["material"], f"{where}.material")
    shapes = read_mitsuba_xml(path, f"{where}.file")
    ids = {s.shape_id for s in shapes} | {s.bsdf_id for s in shapes}
    for tab, key in ((table, "materials"), (labels, "labels")):
        for k in tab:
            if k not in ids:
                raise InputError(f"{where}.{key}.{k}", f"matches no shape or bsdf id in {path.name}")
    out = []
    for sh in shapes:
        material = _xml_material(sh, table, fallback, f"{where}.materials", path)
        sid = sh.shape_id
        label = labels.get(sid) or labels.get(sh.bsdf_id) or (
            sid[5:] if sid.startswith("mesh-") and len(sid) > 5 else sid) or material
        look = parse_appearance(o.get("appearance"), material, f"{where}.appearance")
        out.append(SceneObject("mesh", (), material=material, label=label, part=sid or str(sh.index),
                               vertices=_ro(sh.vertices), faces=_ro(sh.faces), appearance=look, **pose))
    return out


def _xml_material(sh, table: dict, fallback: str | None, field_name: str, path: Path) -> str:
    """Material of an XML shape: ``materials[shape id]``, ``materials[bsdf id]``, the bsdf
    id without a leading "mat-"/"itu_", the ITU type inside a Sionna bsdf, ``material``."""
    from mmfusion.world.materials import MATERIALS

    for key in (sh.shape_id, sh.bsdf_id):
        if key and key in table:
            return _material_name(table[key], f"{field_name}.{key}")
    name = sh.bsdf_id
    for prefix in XML_MATERIAL_PREFIXES:
        if name.lower().startswith(prefix):
            name = name[len(prefix):]
    for cand in (name, sh.material_hint):
        key = _material_key(cand)
        key = ITU_ALIASES.get(key, key)
        if key in MATERIALS:
            return key
    if fallback is not None:
        return fallback
    what = f"bsdf {sh.bsdf_id!r}" if sh.bsdf_id else "no bsdf"
    known = ", ".join(sorted(MATERIALS))
    raise InputError(
        field_name,
        f"{path.name} line {sh.line}: shape {sh.shape_id or sh.index!r} ({what}) has no known "
        f"material; map its shape or bsdf id to one of: {known}",
    )


def _material_key(name: str) -> str:
    return str(name).strip().lower().replace("-", "_").replace(" ", "_")


def _material_name(val, field_name: str) -> str:
    """A known material name (checked here: a mesh must not fail later, in a source)."""
    from mmfusion.world.materials import MATERIALS

    if not isinstance(val, str) or not val:
        raise InputError(field_name, "must be a material name (string)")
    key = ITU_ALIASES.get(_material_key(val), _material_key(val))
    if key not in MATERIALS:
        from mmfusion.plugin_api import did_you_mean

        raise InputError(field_name, f"unknown material {val!r}{did_you_mean(key, MATERIALS)} "
                                     f"(known: {', '.join(sorted(MATERIALS))})")
    return key


def _scale(val, field_name: str, params: dict) -> tuple[float, float, float]:
    """A positive number or a list of 3 (per axis)."""
    vals = _vec(val, 3, field_name, params) if isinstance(val, list) else (_num(val, field_name, params),) * 3
    if any(v <= 0 for v in vals):
        raise InputError(field_name, f"must be > 0, got {val!r}")
    return vals


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


def _unknown(table: dict, known: set, where: str) -> None:
    for key in table:
        if key not in known:
            raise InputError(f"{where}.{key}", f"unknown key (known: {', '.join(sorted(known))})")


def _finite(val, field_name: str) -> float:
    if isinstance(val, bool) or not isinstance(val, (int, float)):
        raise InputError(field_name, f"must be a number, got {val!r}")
    if not math.isfinite(val):
        raise InputError(field_name, f"must be a finite number, got {val!r}")
    if abs(val) > MAX_ABS_VALUE:
        raise InputError(field_name, f"must be at most {MAX_ABS_VALUE:g} in magnitude (metres, "
                                     f"degrees or a factor), got {val!r}")
    return float(val)


def _num(val, field_name: str, params: dict) -> float:
    """A number, or a parameter reference ``"name"``, ``"-name"`` or ``"<k>*name"``."""
    if isinstance(val, str):
        factor, star, name = val.rpartition("*")
        scale = 1.0
        if star:
            try:
                scale = float(factor)
            except ValueError:
                raise InputError(field_name, f"must be 'name' or '<number>*name', got {val!r}") from None
        elif name.startswith("-"):
            name, scale = name[1:], -1.0
        name = name.strip()
        if name not in params:
            raise InputError(field_name, f"names unknown parameter {name!r}")
        return _finite(scale * params[name], field_name)
    return _finite(val, field_name)


def _vec(val, n: int, field_name: str, params: dict) -> tuple[float, ...]:
    if not isinstance(val, list) or len(val) != n:
        raise InputError(field_name, f"must be a list of {n} numbers, got {val!r}")
    return tuple(_num(v, f"{field_name}[{k}]", params) for k, v in enumerate(val))


def load_scene_file(path: Path, overrides: dict | None = None) -> tuple[Scene, dict]:
    """Read a scene file; returns the scene and the whole TOML document."""
    from mmfusion.io.tomlio import read_toml

    doc = read_toml(path)
    scene_doc = {k: v for k, v in doc.items() if k in SCENE_KEYS}
    return parse_scene(scene_doc, str(path), overrides, Path(path).parent), doc
