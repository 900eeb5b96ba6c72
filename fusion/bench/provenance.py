"""What computed a bench folder's cells, so that a resumed bench reuses only the cells the
same spec and the same code would compute again.

- ``bench.json`` in the output folder records the spec (scenes with their lightings,
  fusers, seeds, ``--set`` overrides, plugins). A bench started into a folder that holds
  cells of another spec is refused, naming ``--out``, before anything is written.
- Every cell's JSON records ``code_sha256``: the sha256 of the text files
  (:data:`CODE_SUFFIXES`) of the installed mmfusion package (the code, the shipped scenes
  and bench specs, the weights' record with their sha256) and of its built-in plugins
  (``mmfusion_plugins``: the fusers, estimators, codebooks, sources and depth nets), of
  the source file of every plugin module the spec loads, and of every scene file the spec
  names by path. A cell computed by other code (another release, an edited plugin or
  scene file) is computed again and its files replaced. Files a scene file refers to
  (meshes) are not hashed.
"""

from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path

from mmfusion.errors import InputError

CODE_SUFFIXES = (".py", ".toml", ".json", ".xml")
"""Suffixes of the package files hashed into ``code_sha256``."""
MANIFEST = "bench.json"


def spec_record(spec) -> dict:
    """The spec as plain JSON data (what ``bench.json`` records)."""
    return {"scenes": [[s, list(lights)] for s, lights in spec.scenes], "fusers": list(spec.fusers),
            "seeds": list(spec.seeds), "sets": list(spec.sets), "plugins": list(spec.plugins)}


@functools.lru_cache(maxsize=1)
def _package_sha256() -> str:
    import mmfusion
    import mmfusion_plugins

    h = hashlib.sha256()
    for pkg in (mmfusion, mmfusion_plugins):
        root = Path(pkg.__file__).resolve().parent
        for p in sorted(q for q in root.rglob("*") if q.suffix in CODE_SUFFIXES and q.is_file()):
            h.update(f"{pkg.__name__}/{p.relative_to(root).as_posix()}".encode() + b"\0"
                     + p.read_bytes() + b"\0")
    return h.hexdigest()


def _module_file(name: str) -> Path | None:
    """The source file of an importable plugin module (None if it has none)."""
    import importlib.util

    try:
        found = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    origin = getattr(found, "origin", None)
    return Path(origin) if origin and Path(origin).is_file() else None


def code_sha256(spec) -> str:
    """sha256 of the packages' text files, the spec's plugin modules and the scene files
    ``spec`` names by path."""
    h = hashlib.sha256(_package_sha256().encode())
    for name in spec.plugins:
        p = _module_file(name)
        h.update(name.encode() + b"\0" + (p.read_bytes() if p is not None else b"") + b"\0")
    for scene, _ in spec.scenes:
        p = Path(scene)
        if p.suffix == ".toml" and p.is_file():
            h.update(p.read_bytes())
    return h.hexdigest()


def check_out(out: Path, spec) -> None:
    """Refuse (``--out``) a folder whose ``bench.json`` records another spec."""
    path = Path(out) / MANIFEST
    if not path.is_file():
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8")).get("spec")
    except (OSError, ValueError, AttributeError):
        raise InputError("--out", f"{path} is not a bench record; give another --out") from None
    if old != spec_record(spec):
        raise InputError("--out", f"{out} holds a bench of another spec (scenes, lights, fusers, "
                                  "seeds, sets or plugins differ); give another --out")


def write_manifest(out: Path, spec) -> None:
    from mmfusion import __version__
    from mmfusion.io.atomic import write_json

    write_json(Path(out) / MANIFEST, {"spec": spec_record(spec), "mmfusion": __version__})


def is_current(cell_json: Path, code: str) -> bool:
    """Whether a finished cell's JSON exists and was computed by ``code``."""
    try:
        return json.loads(cell_json.read_text(encoding="utf-8")).get("code_sha256") == code
    except (OSError, ValueError, AttributeError):
        return False
