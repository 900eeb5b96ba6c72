"""Bench specifications: which scenes, lightings, fusers and seeds (a TOML file).

```toml
fusers = ["mmwave", "rgb", "global-ls", "fused"]
seeds = [0]
sets = ["camera.width=640", "camera.height=360"]   # --set overrides for every run
plugins = []                                       # extra plugin modules (as --plugin)

[[scenes]]
name = "conference-room"        # shipped scene name, a .toml path or procedural:SEED
lights = ["on", "off"]          # default ["on"]
```

Shipped specs live in ``mmfusion.datasets`` ``benches/``: ``default`` (the issue's
scenes), ``small`` (the conference room, lights on and off) and ``heldout`` (procedural
rooms outside the shipped set).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mmfusion.errors import InputError
from mmfusion.io.tomlio import read_toml

SPEC_KEYS = {"fusers", "seeds", "sets", "scenes", "plugins"}
SCENE_KEYS = {"name", "lights"}


@dataclass(frozen=True)
class Cell:
    """One bench cell: a scene under one lighting, one seed, one fuser."""

    scene: str
    lights: str
    seed: int
    fuser: str

    @property
    def group(self) -> tuple[str, str, int]:
        """Cells of one group share one pipeline run."""
        return self.scene, self.lights, self.seed

    @property
    def key(self) -> str:
        return f"{scene_stem(self.scene)}__{self.lights}__s{self.seed}__{self.fuser}"


def scene_stem(name: str) -> str:
    """A scene's short name for files and tables: a path's stem, ``procedural:12`` ->
    ``procedural-12``."""
    return Path(name).stem.replace(":", "-")


@dataclass(frozen=True)
class BenchSpec:
    scenes: tuple[tuple[str, tuple[str, ...]], ...]
    fusers: tuple[str, ...]
    seeds: tuple[int, ...]
    sets: tuple[str, ...]
    plugins: tuple[str, ...] = ()

    def cells(self) -> list[Cell]:
        return [Cell(s, lt, seed, f) for s, lights in self.scenes for lt in lights
                for seed in self.seeds for f in self.fusers]


def _benches_dir() -> Path:
    from mmfusion.datasets import __path__ as ds_path

    return Path(list(ds_path)[0]) / "benches"


def shipped_spec(name: str) -> Path | None:
    p = _benches_dir() / f"{name}.toml"
    return p if p.is_file() else None


def shipped_specs() -> list[str]:
    """Names of the shipped bench specs."""
    return sorted(p.stem for p in _benches_dir().glob("*.toml"))


def load_spec(arg: str | None) -> BenchSpec:
    """A spec from a shipped name (default ``default``) or a TOML path, validated: every
    scene and fuser must exist (checked before any work)."""
    arg = arg or "default"
    path = shipped_spec(arg) if not arg.endswith(".toml") else None
    path = path or Path(arg)
    if not path.is_file():
        raise InputError("spec", f"no such bench spec: {arg} (shipped: {', '.join(shipped_specs())})")
    return parse_spec(read_toml(path), str(path))


def _no_repeats(field: str, values: list) -> None:
    seen = set()
    for v in values:
        if v in seen:
            raise InputError(field, f"lists {v!r} twice")
        seen.add(v)


def parse_spec(doc: dict, where: str = "spec") -> BenchSpec:
    from mmfusion.api import load_scene
    from mmfusion.registry import Registry

    unknown = set(doc) - SPEC_KEYS
    if unknown:
        raise InputError(f"spec.{sorted(unknown)[0]}", f"unknown key in {where} (known: {sorted(SPEC_KEYS)})")
    plugins = doc.get("plugins", [])
    if not isinstance(plugins, list) or not all(isinstance(p, str) for p in plugins):
        raise InputError("spec.plugins", "must be a list of module names (as --plugin)")
    fusers = doc.get("fusers", ["mmwave", "rgb", "global-ls", "fused"])
    if not isinstance(fusers, list) or not fusers or not all(isinstance(f, str) for f in fusers):
        raise InputError("spec.fusers", "must be a non-empty list of fuser names")
    known = Registry(tuple(plugins)).names("fuser")
    for f in fusers:
        if f not in known:
            raise InputError("spec.fusers", f"unknown fuser {f!r} (known: {', '.join(known)})")
    _no_repeats("spec.fusers", fusers)
    seeds = doc.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds or not all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise InputError("spec.seeds", "must be a non-empty list of integers >= 0")
    _no_repeats("spec.seeds", seeds)
    sets = doc.get("sets", [])
    if not isinstance(sets, list) or not all(isinstance(s, str) for s in sets):
        raise InputError("spec.sets", "must be a list of KEY=VALUE strings")
    raw = doc.get("scenes")
    if not isinstance(raw, list) or not raw:
        raise InputError("spec.scenes", "must be a non-empty list of [[scenes]] tables")
    scenes = []
    for i, s in enumerate(raw):
        if not isinstance(s, dict) or "name" not in s:
            raise InputError(f"spec.scenes[{i}]", "must be a table with a name")
        bad = set(s) - SCENE_KEYS
        if bad:
            raise InputError(f"spec.scenes[{i}].{sorted(bad)[0]}", "unknown key (known: name, lights)")
        lights = s.get("lights", ["on"])
        if not isinstance(lights, list) or not lights or any(lt not in ("on", "off") for lt in lights):
            raise InputError(f"spec.scenes[{i}].lights", "must be a list of 'on' / 'off'")
        _no_repeats(f"spec.scenes[{i}].lights", lights)
        try:
            load_scene(s["name"])
        except InputError as exc:
            raise InputError(f"spec.scenes[{i}].name", exc.rule) from None
        stem = scene_stem(str(s["name"]))
        for j, (other, _) in enumerate(scenes):
            if scene_stem(other) == stem:
                raise InputError(f"spec.scenes[{i}].name", f"{s['name']!r} has the short name {stem!r} "
                                 f"of spec.scenes[{j}] ({other!r}); cells are named by it, so rename one")
        scenes.append((str(s["name"]), tuple(lights)))
    return BenchSpec(tuple(scenes), tuple(fusers), tuple(seeds), tuple(sets), tuple(plugins))
