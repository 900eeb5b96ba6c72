"""What computed a bench folder's cells, so that a resumed bench reuses only the cells the
same spec and the same code would compute again.

- ``bench.json`` in the output folder records the spec (scenes with their lightings,
  fusers, seeds, ``--set`` overrides, plugins). A bench started into a folder that holds
  cells of another spec is refused, naming ``--out``, before anything is written.
- Every cell's JSON records ``code_sha256``: the sha256 of the installed mmfusion
  package's text files (:data:`CODE_SUFFIXES`: the code, the shipped scenes and bench
  specs, the weights' record with their sha256) and of every scene file the spec names
  by path. A cell computed by other code (another release, an edited scene file) is
  computed again and its files replaced. Plugin modules and files a scene file refers
  to (meshes) are not hashed.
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

    root = Path(mmfusion.__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(q for q in root.rglob("*") if q.suffix in CODE_SUFFIXES and q.is_file()):
        h.update(p.relative_to(root).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def code_sha256(spec) -> str:
    """sha256 of the package's text files and of the scene files ``spec`` names by path."""
    h = hashlib.sha256(_package_sha256().encode())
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
