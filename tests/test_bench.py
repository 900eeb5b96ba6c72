"""``mmfusion bench``: cells, resume after kill -9, reports, bad specs."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

TESTS = Path(__file__).parent
SPEC = """
fusers = ["mmwave", "global-ls", "fused"]
seeds = [0, 1]
sets = ["camera.width=96", "camera.height=54", "codebook.oversampling_h=1",
        "codebook.oversampling_v=1", "render.spp=2", "depth_net.name=test-luma"]
plugins = ["bench_blur_net"]

[[scenes]]
name = "two-walls"
lights = ["on", "off"]
"""


def _bench(tmp_path, spec_text, out, **kw):
    spec = tmp_path / "spec.toml"
    spec.write_text(spec_text)
    env = dict(os.environ, PYTHONPATH=str(TESTS), OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "mmfusion.cli", "bench", str(spec), "--out", str(out), "--quiet"]
    return cmd, env


def _main_cmd(cmd):
    return [cmd[0], "-c", "import sys; from mmfusion.cli import main; sys.exit(main(sys.argv[1:]))",
            *cmd[3:]]


def test_bench_kill_and_resume(tmp_path):
    out = tmp_path / "out"
    cmd, env = _bench(tmp_path, SPEC, out)
    cmd = _main_cmd(cmd)
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    cells = out / "cells"
    deadline = time.time() + 300
    while time.time() < deadline and len(list(cells.glob("*.json"))) < 3:
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    n_before = len(list(cells.glob("*.json")))
    assert 3 <= n_before < 12
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    keys = [(r["scene"], r["lights"], r["seed"], r["fuser"]) for r in rows]
    assert len(keys) == 12 and len(set(keys)) == 12  # 2 lights x 2 seeds x 3 fusers, once each
    assert not list(out.rglob("*.tmp"))
    report = (out / "report.md").read_text()
    assert "## two-walls" in report and "**" in report
    assert (out / "two-walls_on_s0.png").stat().st_size > 1000
    assert float(rows[0]["abs_rel"]) >= 0


@pytest.mark.parametrize("bad,field", [
    ('fusers = ["nope"]\n[[scenes]]\nname = "two-walls"\n', "spec.fusers"),
    ('[[scenes]]\nname = "no-such-scene"\n', "spec.scenes[0].name"),
    ('[[scenes]]\nname = "two-walls"\nlights = ["dim"]\n', "spec.scenes[0].lights"),
    ('fusers = ["mmwave", "mmwave"]\n[[scenes]]\nname = "two-walls"\n', "spec.fusers"),
    ('seeds = [0, 0]\n[[scenes]]\nname = "two-walls"\n', "spec.seeds"),
    ('[[scenes]]\nname = "two-walls"\n[[scenes]]\nname = "two-walls"\nlights = ["off"]\n',
     "spec.scenes[1].name"),
])
def test_bench_bad_spec(tmp_path, bad, field):
    out = tmp_path / "out"
    cmd, env = _bench(tmp_path, bad, out)
    res = subprocess.run(_main_cmd(cmd), env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], res.stderr
    assert not out.exists()


QUICK = """
fusers = ["mmwave"]
seeds = [0, 1]
sets = ["camera.width=96", "camera.height=54", "codebook.oversampling_h=1",
        "codebook.oversampling_v=1"]

[[scenes]]
name = "two-walls"
lights = ["on"]
"""


def test_bench_recomputes_cells_of_other_code_and_keeps_its_own(tmp_path):
    """A cell whose JSON records other code (an earlier release) is computed again; a cell
    of this code is kept as it is (not recomputed, file untouched)."""
    import json

    out = tmp_path / "out"
    cmd, env = _bench(tmp_path, QUICK, out)
    cmd = _main_cmd(cmd)
    first = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    stale = out / "cells" / "two-walls__on__s0__mmwave.json"
    kept = out / "cells" / "two-walls__on__s1__mmwave.json"
    true_abs_rel = json.loads(stale.read_text())["abs_rel"]
    row = json.loads(stale.read_text())
    row.update(code_sha256="0" * 64, abs_rel=99.0)
    stale.write_text(json.dumps(row))
    kept_row = json.loads(kept.read_text())
    kept_row["abs_rel"] = 42.0  # marks the file: a recomputed cell would lose the mark
    kept.write_text(json.dumps(kept_row))
    again = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    redone = json.loads(stale.read_text())
    assert redone["abs_rel"] == true_abs_rel and redone["code_sha256"] == kept_row["code_sha256"]
    assert json.loads(kept.read_text())["abs_rel"] == 42.0
    assert json.loads((out / "bench.json").read_text())["spec"]["fusers"] == ["mmwave"]


def test_bench_refuses_a_folder_of_another_spec(tmp_path):
    """The same --out with other --set overrides: one line naming --out, exit 2, and the
    folder's files are left as they were."""
    out = tmp_path / "out"
    cmd, env = _bench(tmp_path, QUICK, out)
    first = subprocess.run(_main_cmd(cmd), env=env, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    cmd, env = _bench(tmp_path, QUICK.replace("camera.width=96", "camera.width=80"), out)
    res = subprocess.run(_main_cmd(cmd), env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "--out" in lines[0] and "another spec" in lines[0], res.stderr
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_code_hash_follows_the_plugin_modules_of_the_spec(tmp_path, monkeypatch):
    """A cell's ``code_sha256`` changes when a plugin module the spec loads is edited (so
    a resumed bench recomputes its cells), and covers the built-in plugins' package."""
    from mmfusion.bench import provenance
    from mmfusion.bench.spec import BenchSpec

    mod = tmp_path / "my_bench_plugin.py"
    mod.write_text("VALUE = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = BenchSpec((("two-walls", ("on",)),), ("mmwave",), (0,), (), ("my_bench_plugin",))
    first = provenance.code_sha256(spec)
    assert provenance.code_sha256(spec) == first
    mod.write_text("VALUE = 2\n")
    assert provenance.code_sha256(spec) != first
    bare = BenchSpec((("two-walls", ("on",)),), ("mmwave",), (0,), ())
    assert provenance.code_sha256(bare) != provenance.code_sha256(spec)
    # the built-in plugins are hashed with the package
    import mmfusion_plugins

    provenance._package_sha256.cache_clear()
    before = provenance._package_sha256()
    monkeypatch.setattr(mmfusion_plugins, "__file__", str(tmp_path / "__init__.py"))
    provenance._package_sha256.cache_clear()
    assert provenance._package_sha256() != before
    provenance._package_sha256.cache_clear()


def test_bench_refuses_a_folder_that_is_not_a_bench(tmp_path, capsys):
    """``--out`` naming a run's result folder (or any non-empty folder without cells/) is
    refused with one line naming ``--out``, and the folder is left as it was."""
    from mmfusion.cli import main

    out = tmp_path / "a-run"
    out.mkdir()
    (out / ".mmfusion-result").write_text('{"kind": "run", "mmfusion": "0.1.0"}')
    (out / "depth.npy").write_bytes(b"x")
    before = sorted((p.name, p.read_bytes()) for p in out.iterdir())
    spec = tmp_path / "spec.toml"
    spec.write_text('fusers = ["mmwave"]\n[[scenes]]\nname = "two-walls"\n')
    rc = main(["bench", str(spec), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--out" in err[0], err
    assert sorted((p.name, p.read_bytes()) for p in out.iterdir()) == before


def test_a_resumed_bench_clears_what_a_killed_one_was_writing(tmp_path):
    """A kill -9 while the report, a cell or a figure was being written leaves its hidden
    temporary (``.<name>.<random>.tmp``); the next run of the same bench removes them in
    the folder and in ``cells/``, and leaves every other file (a user's ``notes.tmp``, a
    hidden ``.keep``) and the finished cells as they were."""
    out = tmp_path / "out"
    cmd, env = _bench(tmp_path, QUICK, out)
    cmd = _main_cmd(cmd)
    first = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    cells = sorted((out / "cells").glob("*.json"))
    before = {p: p.read_bytes() for p in cells}
    stale = [out / ".report.md.k1x9q2.tmp", out / ".two-walls_on_s0.a8b7c6.png.tmp",
             out / "cells" / ".two-walls__on__s0__mmwave.json.zz3y.tmp"]
    keep = [out / "notes.tmp", out / ".keep"]
    for p in stale + keep:
        p.write_bytes(b"half")
    again = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert not any(p.exists() for p in stale)
    assert all(p.read_bytes() == b"half" for p in keep)
    assert {p: p.read_bytes() for p in cells} == before
