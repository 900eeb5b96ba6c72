"""High-level public API: what ``mmfusion run`` does, as functions.

>>> from mmfusion import api
>>> result = api.run("one-wall", sets=["camera.width=192", "camera.height=108"])
>>> round(result.metrics["depth_mae_m"], 2)  # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path

from mmfusion.config import RunConfig, add_override, parse_set, resolve
from mmfusion.errors import InputError
from mmfusion.registry import Registry
from mmfusion.world.scene import SCENE_KEYS, Scene, load_scene_file

PROCEDURAL = "procedural:"
"""Scene-name prefix of procedural rooms (``procedural:SEED``)."""


def load_scene(scene: str | Path | dict, parameters: dict | None = None) -> tuple[Scene, dict]:
    """A scene: a shipped scene's name, a scene/config ``.toml`` file, ``procedural:SEED``
    (the procedural room SEED of :mod:`mmfusion.vision.procedural`, as the depth net's
    training data are made: a scene outside the shipped set), or a scene document built
    in Python (the dict a scene file parses to: ``name``, ``device``, ``objects``,
    optional config tables; docs/scenes.md), with parameter overrides.

    Returns the scene and the whole document (whose config tables seed the run).
    """
    from mmfusion.datasets import list_scenes, scene_path
    from mmfusion.world.scene import parse_scene

    if isinstance(scene, dict):
        scene_doc = {k: v for k, v in scene.items() if k in SCENE_KEYS}
        return parse_scene(scene_doc, "scene", parameters), scene
    arg = str(scene)
    if arg.startswith(PROCEDURAL):
        from mmfusion.vision.procedural import room_doc

        seed = arg[len(PROCEDURAL):]
        if not seed.isdigit():
            raise InputError("scene", f"{arg!r}: procedural rooms are named procedural:SEED "
                                      "with SEED an integer >= 0")
        doc = room_doc(int(seed))
        return parse_scene({k: v for k, v in doc.items() if k in SCENE_KEYS}, arg, parameters), doc
    path = Path(arg)
    if arg.endswith(".toml") or _exists(path):
        if not _exists(path, "is_file"):
            raise InputError("scene", f"no such scene file: {arg}")
        return load_scene_file(path, parameters)
    shipped = scene_path(arg)
    if shipped is None:
        names = [n for n, _ in list_scenes()]
        from mmfusion.plugin_api import did_you_mean

        raise InputError("scene", f"unknown scene {arg!r}{did_you_mean(arg, names)} "
                                  f"(shipped: {', '.join(names)}; or give a .toml file)")
    return load_scene_file(shipped, parameters)


def _exists(path: Path, test: str = "exists") -> bool:
    """``path.exists()`` (or ``is_file``) with OS errors (a name too long) as InputError."""
    from mmfusion.io.output_dir import describe_os_error, show_path

    try:
        return getattr(path, test)()
    except (OSError, ValueError) as exc:
        why = describe_os_error(exc) if isinstance(exc, OSError) else str(exc)
        raise InputError("scene", f"cannot use {show_path(path)[:80]}: {why}") from None


def prepare(
    scene: str | Path | dict,
    *,
    source: str | None = None,
    codebook: str | None = None,
    estimator: str | None = None,
    fuser: str | None = None,
    seed: int | None = None,
    sets: list[str] = (),
    plugins: tuple[str, ...] = (),
    config: dict | None = None,
) -> tuple[Scene, RunConfig, Registry]:
    """Resolve scene, configuration and plugins without running anything.

    ``sets`` are ``--set`` strings (``"camera.width=480"``); ``config`` is the same as a
    dict of tables (``{"camera": {"width": 480}, "scene": {"distance_m": 4}}``), applied
    after ``sets``. Keys and rules are those of docs/api.md.
    """
    flags: dict = {}
    for section, val in (("source", source), ("codebook", codebook),
                         ("estimator", estimator), ("fuser", fuser)):
        if val is not None:
            flags[section] = {"name": val}
    if seed is not None:
        flags["run"] = {"seed": seed}
    config_sets, scene_sets = parse_set(list(sets))
    dict_sets, dict_scene = config_overrides(config)
    for section, table in dict_sets.items():
        config_sets.setdefault(section, {}).update(table)
    scene_sets.update(dict_scene)
    scene_obj, doc = load_scene(scene, scene_sets)
    file_tables = {k: v for k, v in doc.items() if k not in SCENE_KEYS and k != "provenance"}
    if "provenance" in doc:  # a config.toml written by a run: say what changed since
        from mmfusion.io.provenance import version_differences, warn

        for line in version_differences(doc["provenance"]):
            warn(line)
    # the --plugin modules of this call, of the file (a rerun) and of --set run.plugins
    modules = [*plugins, *_plugin_list(file_tables), *_plugin_list(config_sets)]
    modules = list(dict.fromkeys(modules))
    flags.setdefault("run", {})["plugins"] = modules
    registry = Registry(tuple(modules))
    resolved = resolve(file_tables, flags, config_sets)
    return scene_obj, resolved, registry


def _plugin_list(tables: dict) -> list[str]:
    mods = tables.get("run", {}).get("plugins", []) if isinstance(tables.get("run"), dict) else []
    if not isinstance(mods, list) or not all(isinstance(m, str) and m for m in mods):
        raise InputError("run.plugins", f"must be a list of module names, got {mods!r}")
    return mods


def config_overrides(config: dict | None) -> tuple[dict, dict]:
    """``{"section": {"key": value}}`` -> ``(config tables, scene parameters)``, exactly as
    the same keys given with ``--set`` (:func:`mmfusion.config.add_override`)."""
    tables: dict = {}
    scene: dict = {}
    if config is None:
        return tables, scene
    if not isinstance(config, dict):
        raise InputError("config", f"must be a dict of tables, got {type(config).__name__}")
    for section, table in config.items():
        if not isinstance(table, dict):
            raise InputError(f"config.{section}", f"must be a dict, got {type(table).__name__}")
        for key, val in table.items():
            add_override(tables, scene, str(section), str(key), val)
    return tables, scene


def run(scene: str | Path | dict, progress=None, **kwargs):
    """Run the whole pipeline; keyword arguments as :func:`prepare`. Returns RunResult.

    ``progress``: ``None`` (silent), ``True`` (a tqdm bar: the notebook widget in Jupyter,
    else text on stderr) or a callable ``(stage)`` / ``(stage, fraction)``
    (:mod:`mmfusion.progress`).
    """
    from mmfusion.pipeline import STAGES, run_pipeline
    from mmfusion.progress import StageProgress

    scene_obj, config, registry = prepare(scene, **kwargs)
    if progress is True:
        bar = StageProgress(STAGES, notebook=True)
        try:
            return run_pipeline(scene_obj, config, registry, bar)
        finally:
            bar.close()
    return run_pipeline(scene_obj, config, registry, progress)
