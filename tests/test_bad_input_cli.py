"""Bad input through the CLI: one line on stderr, exit 2, no traceback, no warning printed
before it, nothing written. Broken plugins, Ctrl-C while computing, unsafe scene names."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from conftest import SMALL, run_cli

HOOKS = {
    "exit_on_import": "import sys\nsys.exit(0)\n",
    "hook_raises": textwrap.dedent("""
        from mmfusion.hookspecs import hookimpl

        @hookimpl
        def mmfusion_estimators():
            raise RuntimeError("estimator hook exploded")
    """),
    "hook_non_class": textwrap.dedent("""
        from mmfusion.hookspecs import hookimpl

        @hookimpl
        def mmfusion_estimators():
            return [42]
    """),
    "hook_wrong_base": textwrap.dedent("""
        from mmfusion.hookspecs import hookimpl
        from mmfusion.plugin_api import ChannelSource

        class NotAnEstimator(ChannelSource):
            name = "not-an-estimator"

        @hookimpl
        def mmfusion_estimators():
            return [NotAnEstimator]
    """),
    "hook_exits": textwrap.dedent("""
        import sys
        from mmfusion.hookspecs import hookimpl

        @hookimpl
        def mmfusion_codebooks():
            sys.exit(0)
    """),
}


def one_line(proc, code: int = 2) -> str:
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == code, proc.stderr
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "Warning" not in proc.stderr
    return lines[0]


@pytest.fixture
def plugin_dir(tmp_path):
    for name, code in HOOKS.items():
        (tmp_path / f"{name}.py").write_text(code)
    return tmp_path


@pytest.mark.parametrize("module", sorted(HOOKS))
def test_broken_plugin_module_refused_naming_plugin_and_module(plugin_dir, module, monkeypatch):
    from mmfusion.errors import InputError
    from mmfusion.registry import Registry

    monkeypatch.syspath_prepend(str(plugin_dir))
    with pytest.raises(InputError) as err:
        Registry((module,))
    assert err.value.field == "--plugin" and f"module {module!r}" in err.value.rule
    assert str(err.value).isprintable()
    Registry((module,), strict=False)  # `mmfusion plugins` lists it instead


@pytest.mark.parametrize("module", ["exit_on_import", "hook_raises"])
def test_broken_plugin_module_is_one_line_exit_2(plugin_dir, module):
    out = plugin_dir / "o"
    proc = run_cli(["run", "one-wall", *SMALL, "--plugin", module, "--out", out],
                   cwd=plugin_dir, pythonpath=plugin_dir, timeout=120)
    line = one_line(proc)
    assert line.startswith("mmfusion: error: --plugin: ") and f"module {module!r}" in line
    assert not out.exists()


def test_plugins_lists_broken_modules_under_failed_to_load(plugin_dir):
    args = [a for m in sorted(HOOKS) for a in ("--plugin", m)]
    proc = run_cli(["plugins", *args], cwd=plugin_dir, pythonpath=plugin_dir, timeout=120)
    assert proc.returncode == 0, proc.stderr
    failed = proc.stdout.split("failed to load:")[1]
    for module in HOOKS:
        assert f"module {module}" in failed
    assert "estimator hook exploded" in failed and "SystemExit" in failed


def _install_broken_entry_point(site):
    """A distribution found by importlib.metadata whose entry point exits on import."""
    dist = site / "brokenpkg-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: brokenpkg\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[mmfusion]\nbroken-ep = broken_ep_mod\n")
    (site / "broken_ep_mod.py").write_text("import sys\nsys.exit(0)\n")


def test_broken_installed_plugin_warns_and_the_run_goes_on(tmp_path):
    site = tmp_path / "site"
    _install_broken_entry_point(site)
    out = tmp_path / "o"
    proc = run_cli(["run", "one-wall", *SMALL, "--out", out], pythonpath=site, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mmfusion: warning: plugin 'broken-ep'")
    assert "module 'broken_ep_mod'" in lines[0] and "SystemExit" in lines[0]
    assert (out / "metrics.json").is_file()
    listing = run_cli(["plugins"], pythonpath=site, timeout=120)
    assert "broken-ep" in listing.stdout.split("failed to load:")[1]


def test_requesting_a_name_a_broken_plugin_may_provide_names_it(tmp_path):
    site = tmp_path / "site"
    _install_broken_entry_point(site)
    proc = run_cli(["run", "one-wall", *SMALL, "--source", "broken-ep", "--out", tmp_path / "o"],
                   pythonpath=site, timeout=120)
    assert proc.returncode == 2
    err = proc.stderr.strip().splitlines()
    assert err[-1].startswith("mmfusion: error: source.name: unknown source 'broken-ep'")
    assert "module 'broken_ep_mod'" in err[-1] and "Traceback" not in proc.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("sets, field", [
    (["camera.aspect=1e308"], "camera.aspect"),               # was blamed on distortion
    (["radio.tx_power_dbm=30\n[array]\nn_h=4"], "--set"),
    (["camera.distortion=" + "[" * 3000 + "]" * 3000], "--set"),
])
def test_bad_values_one_line(sets, field, tmp_path):
    args = [a for s in sets for a in ("--set", s)]
    line = one_line(run_cli(["run", "one-wall", *SMALL, *args, "--out", tmp_path / "o"],
                            timeout=120))
    assert line.startswith(f"mmfusion: error: {field}: ")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name", ["../../escaped", "/tmp/absolute-scene-name"])
def test_unsafe_scene_name_never_picks_the_output_folder(tmp_path, name):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    (work / "s.toml").write_text(f'name = "{name}"\n[[objects]]\nkind = "rectangle"\n'
                                 'material = "concrete"\nsize = [3.0, 2.0]\ncenter = [0.0, 4.0, 0.0]\n')
    line = one_line(run_cli(["run", "s.toml", *SMALL], cwd=work, timeout=120))
    assert "scene.name" in line
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a", "b", "s.toml"]


def test_ctrl_c_while_computing_exit_130_nothing_written(tmp_path):
    code = ("import os, signal, sys\n"
            "import mmfusion.radio.sensing as s\n"
            "real = s.simulate_measurements\n"
            "def stop(*a, **k):\n"
            "    os.kill(os.getpid(), signal.SIGINT)\n"
            "    return real(*a, **k)\n"
            "s.simulate_measurements = stop\n"
            "signal.signal(signal.SIGINT, signal.default_int_handler)  # as on a terminal\n"
            "from mmfusion.cli import main\n"
            "sys.exit(main(sys.argv[1:]))\n")
    out = tmp_path / "o"
    proc = subprocess.run([sys.executable, "-c", code, "run", "one-wall", *SMALL, "--out",
                           str(out)], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ), check=False)
    assert "interrupted" in one_line(proc, 130)
    assert list(tmp_path.iterdir()) == []
