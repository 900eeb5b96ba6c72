"""The ``sionna`` channel source: monostatic paths from Sionna RT's ``PathSolver``.

Pipeline (docs/sionna.md): scene -> Sionna scene (:mod:`mmfusion.raytrace.sionna_scene`,
traced in the device's paper frame x right, y forward, z up; see ``SceneFrame.device``)
-> one transmitter and one receiver, each a single isotropic antenna, at the array
reference point -> ``PathSolver`` (specular + diffuse reflection, refraction, optional
diffraction, no LoS) -> an extra pass for diffuse returns seen through glass -> the exact
specular return of curved surfaces in place of Sionna's flat-facet one ->
:class:`mmfusion.paths.Paths` in the camera frame.

Two corrections to what Sionna computes (docs/sionna.md, measured there):

* ``scattering_reference = "incident"`` (default): the materials' S is the scattered-to-
  incident field ratio of Table materials; Sionna's native model ("reflected") scales
  every diffuse field by the Fresnel |Gamma| as well (:func:`~mmfusion_plugins.
  sionna_scene.set_scattering_reference`).
* ``curved_specular = true`` (default): Sionna traces a cylinder as flat facets and
  reflects off each as an infinite plane. Its specular paths that reflect off a curved
  lateral surface are dropped, and the geometric-optics specular return of each visible
  curved surface is added: the flat-plate (image) value times sqrt(r / (r + d)).

Conversion (eq. radarchannel): Sionna's ``a`` is the passband coefficient without the
carrier phase; Paths.gain = a exp(-j 2 pi f_c tau). Angles (theta, phi) are zenith and
azimuth in the Sionna scene frame, u = (sin th cos ph, sin th sin ph, cos th), rotated
into the camera frame by ``SceneFrame.to_camera``. Sionna's arrival angles point from the
receiver back toward the incoming wave, as mmfusion's ``aoa`` does: no sign change.
"""

from __future__ import annotations

from mmfusion.errors import InputError
from mmfusion.hookspecs import hookimpl
from mmfusion.paths import Paths
from mmfusion.plugin_api import ChannelSource, SourceContext
from mmfusion.raytrace.sionna_scene import (
    SCATTERING_REFERENCES,
    SceneFrame,
    SionnaScene,
    file_frame,
    mesh_items,
    override_materials,
    parse_mesh_specs,
    scene_from_mesh_files,
    scene_from_meshes,
    scene_from_xml,
)
from mmfusion.raytrace.sionna_trace import trace

POLARIZATIONS = ("V", "H")


FILE_FRAMES = ("world", "camera")


class SionnaSource(ChannelSource):
    """Ray-traced monostatic paths from Sionna RT (specular + diffuse, refraction)."""

    name = "sionna"
    description = "Sionna RT PathSolver: specular + diffuse (directive with backscatter) paths"
    defaults = {
        "max_depth": 3,
        "samples_per_src": 1_000_000,
        "max_paths": 2_000_000,
        "specular": True,
        "diffuse": True,
        "refraction": True,
        "diffraction": False,
        "polarization": "V",
        "deterministic": True,
        "seed": -1,
        "xml": "",
        "meshes": [],
        "files_frame": "world",
        "thickness": [],
        "see_through": ["glass"],
        "mesh_segments": 64,
        "scattering_reference": "incident",
        "curved_specular": True,
        "materials": [],
    }
    option_help = {
        "max_depth": "largest number of interactions per path (1..10)",
        "samples_per_src": "rays shot from the transmitter",
        "max_paths": "largest number of paths kept per source",
        "specular": "specular reflection", "diffuse": "diffuse reflection",
        "refraction": "refraction (transmission through slabs)",
        "diffraction": "edge diffraction (1.8x the time, paths 12 dB weaker: docs/sionna.md)",
        "polarization": "antenna polarisation",
        "deterministic": "Sionna's deterministic (Fibonacci) ray directions",
        "seed": "Sionna's sampling seed (-1 = drawn from the run's seed)",
        "xml": "trace this Mitsuba XML scene instead of the scene's objects",
        "meshes": "trace these 'file.ply:material' PLY/OBJ meshes instead",
        "files_frame": "frame of xml/meshes files",
        "thickness": "'material=metres' slab thicknesses",
        "see_through": "materials given the see-through pass for diffuse returns behind them",
        "mesh_segments": "sides of the polygon that stands for a cylinder",
        "scattering_reference": "what S is relative to (docs/sionna.md)",
        "curved_specular": "exact specular return of curved surfaces in place of facets'",
        "materials": "'label=material' overrides of object materials",
    }
    option_choices = {"polarization": POLARIZATIONS, "files_frame": FILE_FRAMES,
                      "scattering_reference": SCATTERING_REFERENCES}

    def paths(self, ctx: SourceContext) -> Paths:
        """Trace the scene of ``ctx`` and return its :class:`Paths` (camera frame)."""
        o = self._checked_options()
        sc = self.build_scene(ctx)
        seed = o["seed"] if o["seed"] >= 0 else int(ctx.rng.integers(0, 2**31 - 1))
        return trace(
            sc,
            carrier_hz=ctx.carrier_hz,
            max_depth=o["max_depth"],
            samples_per_src=o["samples_per_src"],
            max_paths=o["max_paths"],
            specular=o["specular"],
            diffuse=o["diffuse"],
            refraction=o["refraction"],
            diffraction=o["diffraction"],
            polarization=o["polarization"],
            deterministic=o["deterministic"],
            seed=seed,
            see_through=o["see_through"],
            scattering_reference=o["scattering_reference"],
            curved_specular=o["curved_specular"],
        )

    def _checked_options(self) -> dict:
        o = self.options
        if not 1 <= o["max_depth"] <= 10:
            raise InputError("source.max_depth", f"must be in 1..10, got {o['max_depth']}")
        if o["samples_per_src"] < 1:
            raise InputError("source.samples_per_src", "must be >= 1")
        if o["max_paths"] < 1:
            raise InputError("source.max_paths", "must be >= 1")
        if o["mesh_segments"] < 3:
            raise InputError("source.mesh_segments", "must be >= 3")
        if o["polarization"] not in POLARIZATIONS:
            raise InputError("source.polarization", f"must be one of {POLARIZATIONS}")
        if o["files_frame"] not in FILE_FRAMES:
            raise InputError("source.files_frame", f"must be one of {FILE_FRAMES}")
        if o["scattering_reference"] not in SCATTERING_REFERENCES:
            raise InputError("source.scattering_reference",
                             f"must be one of {SCATTERING_REFERENCES}")
        self.material_overrides()
        if not (o["specular"] or o["diffuse"] or o["refraction"] or o["diffraction"]):
            raise InputError("source", "enable at least one of specular, diffuse, refraction")
        if o["xml"] and o["meshes"]:
            raise InputError("source.xml", "give either xml or meshes, not both")
        return o

    def thickness_map(self) -> dict[str, float]:
        """``thickness = ["glass=0.006", ...]`` -> {material: slab thickness [m]}."""
        out = {}
        for item in self.options["thickness"]:
            key, sep, val = str(item).partition("=")
            try:
                out[key.strip()] = float(val)
            except ValueError:
                sep = ""
            if not sep:
                raise InputError("source.thickness", f"entries are 'material=metres', got {item!r}")
        return out

    def material_overrides(self) -> dict[str, str]:
        """``materials = ["wall=glass", ...]`` -> {object label: material name}."""
        out = {}
        for item in self.options["materials"]:
            label, sep, name = str(item).partition("=")
            if not sep or not label.strip() or not name.strip():
                raise InputError("source.materials",
                                 f"entries are 'label=material', got {item!r}")
            out[label.strip()] = name.strip()
        return out

    def build_scene(self, ctx: SourceContext) -> SionnaScene:
        """The Sionna scene of ``ctx`` (from ``xml``, ``meshes`` or the scene geometry)."""
        o = self.options
        thickness = self.thickness_map()
        if o["meshes"]:
            parse_mesh_specs(o["meshes"])
        if o["xml"]:
            return scene_from_xml(o["xml"], ctx.carrier_hz, file_frame(ctx, o["files_frame"]))
        if o["meshes"]:
            if o["files_frame"] == "camera":  # rotate camera-frame files into the device frame
                frame = SceneFrame.device(ctx.array_offset_m)
                return scene_from_mesh_files(o["meshes"], ctx.carrier_hz, frame, thickness,
                                             file_to_scene=frame.to_camera.T)
            frame = file_frame(ctx, "world")
            return scene_from_mesh_files(o["meshes"], ctx.carrier_hz, frame, thickness)
        if ctx.scene is None:
            raise InputError("scene", "the sionna source needs a scene (or the xml/meshes option)")
        items = mesh_items(ctx.scene.geometry(), o["mesh_segments"])
        items = override_materials(items, self.material_overrides(), ctx.carrier_hz)
        return scene_from_meshes(items, ctx.carrier_hz, SceneFrame.device(ctx.array_offset_m),
                                 thickness)


@hookimpl
def mmfusion_channel_sources():
    return [SionnaSource]
