"""Interoperation with the real DeepMIMO 4.0.5 and Wireless InSite tools (docs/interop.md).

The fixtures ``datasets/samples/deepmimo_sionna_wall`` (all paths) and
``deepmimo_sionna_wall_capped`` (DeepMIMO's default 25) were made by DeepMIMO's own Sionna
exporter and converter (scripts/make_deepmimo_fixture.py, in a separate environment:
DeepMIMO cannot be installed next to Sionna RT 2.2), from the rays ``--source sionna``
traces for ``one-wall`` at 3.5 m with ``source.samples_per_src=200000, source.seed=7``.
DeepMIMO itself cannot run here, so what mmfusion writes is checked against the field
lists DeepMIMO 4.0.5's loader and summary read (quoted below with their source files).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import SMALL, run_cli
from mmfusion.constants import SPEED_OF_LIGHT
from mmfusion.errors import InputError
from mmfusion.io.deepmimo import (
    CONVERTER_PHASE,
    DEEPMIMO_MAX_PATHS,
    detect_phase_convention,
    list_pairs,
    load_deepmimo_paths,
    looks_capped,
    matrix_filename,
    read_deepmimo,
    write_deepmimo,
)
from mmfusion.io.p2m import INSITE_HEADER_LINES, format_p2m, load_p2m_paths, parse_p2m
from mmfusion.io.paths_npz import load_paths
from mmfusion.paths import Paths
from mmfusion.raytrace.tables import position_within

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "datasets" / "samples"
FULL = SAMPLES / "deepmimo_sionna_wall"
CAPPED = SAMPLES / "deepmimo_sionna_wall_capped"
DISTANCE_M = 3.5
RAYS = ["--set", "source.samples_per_src=200000", "--set", "source.seed=7"]
RUN = ["--set", f"scene.distance_m={DISTANCE_M}", *SMALL, "--seed", "11"]
MAP_TOL_M = 1e-3
"""|range/depth map difference| [m] allowed between the DeepMIMO fixture and the live
Sionna run on the same rays. DeepMIMO stores float32: delays to 1.4e-15 s (0.2 um of
range), power to 1e-5 dB, phase to 1e-5 deg, and the carrier term 360 f_c tau rebuilt from
the float32 delay to 0.03 deg; no estimator decision moves by a bin for that, so the maps
agree to float32 rounding of the ranges (measured: 9.5e-7 m); 1 mm leaves room for one
moved decision of a sub-bin interpolation."""


def _maps(folder: Path) -> dict:
    return {k: np.load(folder / f"{k}.npy").astype(np.float64) for k in ("range", "depth")}


def _max_diff(a: np.ndarray, b: np.ndarray) -> float:
    assert np.array_equal(np.isfinite(a), np.isfinite(b))
    ok = np.isfinite(a)
    return float(np.max(np.abs(a[ok] - b[ok]))) if ok.any() else 0.0


# --- item 1 + tests: the DeepMIMO fixture gives --source sionna's range map ------------


@pytest.fixture(scope="module")
def fixture_runs(tmp_path_factory, sionna_runs):
    tmp = tmp_path_factory.mktemp("interop")
    out = {}
    npz = tmp / "sionna.npz"
    proc = run_cli(["run", "one-wall", "--source", "sionna", *RAYS, *RUN, "--out", tmp / "sionna",
                    "--save-paths", npz])
    assert proc.returncode == 0, proc.stderr
    out["sionna"] = tmp / "sionna"
    for name, sets in {
        "deepmimo": [],
        "deepmimo-no-carrier": ["--set", "source.phase_convention=with-carrier"],
        "capped": ["--set", f"source.folder={CAPPED}"],
    }.items():
        folder = ["--set", f"source.folder={FULL}"] if name != "capped" else []
        proc = run_cli(["run", "one-wall", "--source", "deepmimo", *folder, *sets, *RUN,
                        "--out", tmp / name])
        assert proc.returncode == 0, f"{name}: {proc.stderr}"
        out[name] = tmp / name
        out[name + ".stderr"] = proc.stderr
    out["npz"] = npz
    return out


def test_fixture_gives_the_sionna_range_map(fixture_runs):
    ref = _maps(fixture_runs["sionna"])
    got = _maps(fixture_runs["deepmimo"])
    assert np.mean(np.isfinite(ref["depth"])) > 0.99
    for key in ref:
        assert _max_diff(ref[key], got[key]) <= MAP_TOL_M, key
    assert fixture_runs["deepmimo.stderr"] == ""  # all paths kept: no cap warning


def test_fixture_paths_are_the_sionna_rays(fixture_runs):
    """Same rays: delays to a few float32 roundings (Sionna's own tau is float32; its
    last bits follow the CPU that Dr.Jit's LLVM backend compiles for, so a fresh trace on
    another machine differs from the stored fixture by up to ~4 ulp: rtol 1e-6, i.e.
    0.02 ps or 7 um of path at 23 ns), and the channel at 9 frequencies across +-1 GHz
    (an order-free sum over the paths) to 2e-5 of the sum of the paths' magnitudes: each
    path carries DeepMIMO's float32 power (1e-5 dB) and phase (1e-5 deg) and the fresh
    trace's last bits, ~1e-5 of its own gain, and the 4982 paths cancel to about 1 % of
    their summed magnitude, so the error is bounded by the magnitudes, not by the sum
    (measured on a CPU other than the fixture's: 8e-6 of it)."""
    ref = load_paths(fixture_runs["npz"])
    got = load_deepmimo_paths(FULL, None, carrier_hz=ref.carrier_hz)
    assert len(got) == len(ref) == 4982
    np.testing.assert_allclose(np.sort(got.delay_s), np.sort(ref.delay_s), rtol=1e-6, atol=0)
    df = np.linspace(-1e9, 1e9, 9)[:, None]

    def h(p: Paths) -> np.ndarray:
        return np.sum(p.gain[None, :] * np.exp(-2j * np.pi * df * p.delay_s[None, :]), axis=1)

    np.testing.assert_allclose(h(got), h(ref), rtol=0, atol=2e-5 * np.sum(np.abs(ref.gain)))


def test_phase_convention_matters(fixture_runs):
    """Without the carrier term the diffuse paths add up coherently: a different map."""
    ref = _maps(fixture_runs["sionna"])["range"]
    wrong = _maps(fixture_runs["deepmimo-no-carrier"])["range"]
    assert _max_diff(ref, wrong) > 0.05


def test_capped_copy_warns_once(fixture_runs):
    err = fixture_runs["capped.stderr"].strip().splitlines()
    assert len(err) == 1, err
    assert "looks cut" in err[0] and "MAX_PATHS" in err[0] and "dm.convert" in err[0]
    assert "delay_t000_tx000_r000.npz" in err[0]


def test_looks_capped_rule():
    nan = np.nan
    assert looks_capped(np.ones((2, DEEPMIMO_MAX_PATHS)))
    assert looks_capped(np.vstack([np.ones(DEEPMIMO_MAX_PATHS), np.full(DEEPMIMO_MAX_PATHS, nan)]))
    assert not looks_capped(np.ones((1, DEEPMIMO_MAX_PATHS + 1)))
    row = np.ones(DEEPMIMO_MAX_PATHS)
    row[-1] = nan
    assert not looks_capped(np.vstack([np.ones(DEEPMIMO_MAX_PATHS), row]))
    assert not looks_capped(np.full((1, DEEPMIMO_MAX_PATHS), nan))


def test_phase_convention_table_and_override(tmp_path):
    params = json.loads((FULL / "params.json").read_text())
    assert params["rt_params"]["raytracer_name"] == "Sionna Ray Tracing"
    assert detect_phase_convention(params) == "without-carrier"
    assert detect_phase_convention({"rt_params": {"raytracer_name": "Remcom Wireless Insite"}}) == (
        "with-carrier")
    assert detect_phase_convention({"rt_params": {"raytracer_name": "mmfusion"}}) == "with-carrier"
    assert detect_phase_convention(params, "with-carrier") == "with-carrier"
    for name in ("Aerial Omniverse Digital Twin", None, ["x"]):
        with pytest.raises(InputError) as e:
            detect_phase_convention({"rt_params": {"raytracer_name": name}})
        assert "source.phase_convention" in e.value.rule
    with pytest.raises(InputError) as e:
        detect_phase_convention(params, "sometimes")
    assert e.value.field == "source.phase_convention"
    assert set(CONVERTER_PHASE) == {"Sionna Ray Tracing", "Remcom Wireless Insite", "mmfusion"}


def test_without_carrier_adds_the_carrier_term():
    """Hand value: the specular path of the fixture, stored phase p at delay tau, comes
    back with phase p - 360 f_c tau (eq. radarchannel)."""
    pair = read_deepmimo(FULL)
    a = pair.arrays
    k = int(np.nanargmin(a["delay"][0]))
    tau, phase, power = a["delay"][0, k], a["phase"][0, k], a["power"][0, k]
    p = load_deepmimo_paths(FULL, None)
    j = int(np.argmin(p.delay_s))
    want = 10 ** (power / 20) * np.exp(1j * np.deg2rad(phase - 360.0 * pair.carrier_hz * tau))
    np.testing.assert_allclose(p.gain[j], want, rtol=1e-9)
    assert abs(p.delay_s[j] * SPEED_OF_LIGHT / 2 - DISTANCE_M) < 1e-6


# --- item 3: monostatic folders from DeepMIMO ------------------------------------------


def test_monostatic_pair_chosen_by_default():
    assert list_pairs(FULL) == [(0, 0, 0), (0, 0, 1)]
    pair = read_deepmimo(FULL)
    assert (pair.tx_set, pair.rx_set) == (0, 0)  # DeepMIMO's BS-BS pair
    assert read_deepmimo(FULL, rx_set=1).rx_set == 1


def test_receiver_at_5cm_float32_tolerance_and_error_names_rx_pos():
    rx = read_deepmimo(FULL, rx_set=1).arrays["rx_pos"][1]
    assert np.float32(rx[0]) == np.float32(0.05) and rx[0] > 0.05  # 0.0500000007 m
    p = load_deepmimo_paths(FULL, None, rx_set=1, rx_index=1, position_tol_m=0.05)
    assert len(p) > 100
    with pytest.raises(InputError) as e:
        load_deepmimo_paths(FULL, None, rx_set=1, rx_index=1, position_tol_m=0.049)
    assert e.value.field.endswith("rx_pos_t000_tx000_r001.npz:rx_pos[1]"), e.value
    assert "receiver" in e.value.rule


def test_position_within_is_float32_aware():
    f32 = float(np.float32(0.05))
    assert f32 > 0.05 and position_within(f32, 0.05, np.array([f32, 0, 0]))
    assert not position_within(0.0501, 0.05, np.array([0.0501, 0, 0]))
    assert not position_within(1e300, 0.05, np.array([1e300, 0, 0]), np.zeros(3))
    far = np.array([8.0, 0.0, 0.0])  # the slack is 2 float32 ulps of 8 m: 1.9e-6 m
    assert position_within(0.05 + 1.5e-6, 0.05, far) and not position_within(0.05 + 3e-6, 0.05, far)


# --- item 4: what mmfusion writes, DeepMIMO's tools accept -----------------------------

DEEPMIMO_RT_PARAMS = {
    # deepmimo 4.0.5 core/rt_params.py RayTracingParameters (every field), read by
    # datasets/summary.py summary() with [] (KeyError when missing); type each must have
    "raytracer_name": str, "raytracer_version": str, "frequency": (int, float),
    "max_path_depth": int, "max_reflections": int, "max_diffractions": int,
    "max_scattering": int, "max_transmissions": int, "diffuse_reflections": int,
    "diffuse_diffractions": int, "diffuse_transmissions": int,
    "diffuse_final_interaction_only": bool, "diffuse_random_phases": bool,
    "terrain_reflection": bool, "terrain_diffraction": bool, "terrain_scattering": bool,
    "num_rays": int, "ray_casting_method": str, "synthetic_array": bool,
    "ray_casting_range_az": (int, float), "ray_casting_range_el": (int, float),
    "gps_bbox": list, "raw_params": dict,
}
DEEPMIMO_SCENE = ("num_scenes", "n_objects", "n_vertices", "n_faces", "n_triangular_faces")
"""datasets/load.py load() (num_scenes) and datasets/summary.py summary() (the rest)."""
DEEPMIMO_TXRX = ("name", "id", "is_tx", "is_rx", "num_points", "num_active_points", "num_ant",
                 "dual_pol")
"""datasets/load.py _validate_txrx_sets / _process_str_sets and summary() per set."""
DEEPMIMO_MATRICES = ("aoa_az", "aoa_el", "aod_az", "aod_el", "power", "phase", "delay",
                     "rx_pos", "tx_pos", "inter")
"""datasets/load.py _load_tx_rx_raydata (inter_pos as well; a missing file loads as None)."""


def _paths(letters: list[str]) -> Paths:
    rng = np.random.default_rng(3)
    n = len(letters)
    d = rng.normal(size=(n, 3))
    return Paths.build(rng.uniform(2e-8, 5e-8, n), 1e-4 * np.exp(1j * rng.uniform(-3, 3, n)),
                       d, d, letters, 60e9, meta={"source": "sionna", "samples_per_src": 1000})


def _rx_only_sets(params: dict) -> list[int]:
    """DeepMIMO's default ``rx_sets="rx_only"``: sets that are rx and not tx."""
    sets = params["txrx_sets"]
    return [s["id"] for k, s in sorted(sets.items()) if s["is_rx"] and not s["is_tx"]]


def test_written_folder_has_what_deepmimo_reads(tmp_path):
    folder = write_deepmimo(_paths(["R", "S", "RS", "RRT"]), None, tmp_path / "w")
    params = json.loads((folder / "params.json").read_text())
    rt = params["rt_params"]
    for key, typ in DEEPMIMO_RT_PARAMS.items():
        assert isinstance(rt[key], typ) and (typ is not int or not isinstance(rt[key], bool)), key
    assert (rt["max_path_depth"], rt["max_reflections"], rt["max_scattering"],
            rt["max_transmissions"], rt["diffuse_reflections"], rt["num_rays"]) == (3, 2, 1, 1, 1, 1000)
    assert all(k in params["scene"] for k in DEEPMIMO_SCENE)
    assert params["materials"] == {}
    for s in params["txrx_sets"].values():
        assert all(k in s for k in DEEPMIMO_TXRX)
    tx_sets = [s["id"] for s in params["txrx_sets"].values() if s["is_tx"]]
    assert tx_sets == [0] and params["txrx_sets"]["txrx_set_0"]["is_rx"]  # BS-BS set
    assert _rx_only_sets(params) == [1]  # what dm.load loads by default
    for r in (0, 1):  # DeepMIMO's monostatic layout: BS-BS pair r000 and the rx set r001
        for key in DEEPMIMO_MATRICES:
            assert (folder / matrix_filename(key, 0, 0, r)).is_file(), (key, r)
    assert not list(folder.glob("inter_pos_*"))  # 2+ bounces: points unknown, file left out
    assert read_deepmimo(folder).rx_set == 0
    with pytest.raises(InputError) as e:
        write_deepmimo(_paths(["R"]), None, tmp_path / "x", rx_set=0)
    assert e.value.field == "rx_set"


def test_single_bounce_inter_pos_are_the_true_points(tmp_path):
    p = _paths(["R", "S", "S"])
    folder = write_deepmimo(p, None, tmp_path / "w")
    pos = np.load(folder / matrix_filename("inter_pos", 0, 0, 1))["inter_pos"]
    assert pos.shape == (1, 3, 1, 3)
    back = load_deepmimo_paths(folder, None)
    # monostatic single bounce: the point is c tau / 2 along the departure direction, and
    # the path length is twice its distance from the array
    np.testing.assert_allclose(2 * np.linalg.norm(pos[0, :, 0], axis=1),
                               back.delay_s * SPEED_OF_LIGHT, rtol=1e-12)


# --- item 5: InSite's own header layout ------------------------------------------------


def _deepmimo_style_read(text: str) -> list[tuple[int, list[str]]]:
    """The line arithmetic of DeepMIMO 4.0.5's converters/wireless_insite/p2m_parser.py
    paths_parser: receiver count on line 22 (LINE_START = 22), then per receiver
    '<rx> <n>', a summary line when n > 0, and per path 4 + n_inter lines (path line,
    interaction string, Tx, interactions, Rx). Returns (rx, path lines)."""
    lines = text.splitlines()
    n_rx = int(lines[INSITE_HEADER_LINES])
    i, out = INSITE_HEADER_LINES + 1, []
    for _ in range(n_rx):
        rx, n = (int(t) for t in lines[i].split())
        i += 2 if n else 1
        rows = []
        for _ in range(n):
            rows.append(lines[i])
            i += 4 + int(lines[i].split()[1])
        out.append((rx, rows))
    return out


def test_p2m_written_in_insite_layout():
    p = _paths(["R", "S", "RS", "RRT"])
    text = format_p2m(p, None, 30.0)
    lines = text.splitlines()
    assert all(s.startswith("#") for s in lines[:INSITE_HEADER_LINES]) and INSITE_HEADER_LINES == 21
    assert lines[INSITE_HEADER_LINES] == "1"  # line 22: the number of receivers
    ((rx, rows),) = _deepmimo_style_read(text)
    assert rx == 1 and len(rows) == 4
    np.testing.assert_allclose([float(r.split()[4]) for r in rows], p.delay_s, rtol=1e-15)
    back = parse_p2m(text).receiver(1)
    assert back.interaction == ("R", "S", "RS", "RRT")


def test_p2m_old_seven_line_header_still_reads():
    p = _paths(["R", "S"])
    text = format_p2m(p, None, 30.0)
    old = "\n".join(["# mmfusion .p2m (older layout)"] * 7 + text.splitlines()[INSITE_HEADER_LINES:])
    a = parse_p2m(text).receiver(1)
    b = parse_p2m(old).receiver(1)
    np.testing.assert_array_equal(a.toa_s, b.toa_s)
    np.testing.assert_array_equal(a.phase_deg, b.phase_deg)


# --- item 6: --save-paths writes npz, p2m or a DeepMIMO folder -------------------------


@pytest.mark.parametrize(
    ("name", "extra", "fmt"),
    [("p.npz", [], "npz"), ("wall.paths.t001_01.r002.p2m", [], "p2m"), ("dm", [], "deepmimo"),
     ("dm2.x", ["--paths-format", "deepmimo"], "deepmimo")],
)
def test_save_paths_formats(tmp_path, name, extra, fmt):
    target = tmp_path / name
    src = ["--source", "paths-npz", "--set", "source.file=sample:wall_paths.npz"]
    proc = run_cli(["run", "one-wall", *src, *SMALL, "--out", tmp_path / "o",
                    "--save-paths", target, *extra])
    assert proc.returncode == 0, proc.stderr
    ref = load_paths(SAMPLES / "wall_paths.npz")
    if fmt == "npz":
        got = load_paths(target)
    elif fmt == "p2m":
        got = load_p2m_paths(target, None, tx_power_dbm=30.0, carrier_hz=60e9)
    else:
        got = load_deepmimo_paths(target, None, carrier_hz=60e9)
        assert not list(tmp_path.glob(".*tmp*"))
    np.testing.assert_allclose(np.sort(got.delay_s), np.sort(ref.delay_s), rtol=1e-15)
    np.testing.assert_allclose(np.sort(np.abs(got.gain)), np.sort(np.abs(ref.gain)), rtol=1e-12)


def test_save_paths_bad_format(tmp_path):
    src = ["--source", "paths-npz", "--set", "source.file=sample:wall_paths.npz"]
    for args, field in [
        (["--save-paths", tmp_path / "p.txt"], "--save-paths"),
        (["--paths-format", "p2m"], "--paths-format"),
    ]:
        proc = run_cli(["run", "one-wall", *src, *SMALL, "--out", tmp_path / "o", *args])
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
        assert f"error: {field}" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_save_paths_deepmimo_replaces_only_its_own_folders(tmp_path):
    src = ["--source", "paths-npz", "--set", "source.file=sample:wall_paths.npz"]
    other = tmp_path / "mine"
    other.mkdir()
    (other / "thesis.tex").write_text("precious")
    for target, out, words in [(other, tmp_path / "o", "not a DeepMIMO folder mmfusion wrote"),
                               (tmp_path, tmp_path / "o", "not a DeepMIMO folder mmfusion wrote"),
                               (tmp_path / "dm", tmp_path / "dm" / "o", "must not contain --out")]:
        proc = run_cli(["run", "one-wall", *src, *SMALL, "--out", out, "--save-paths", target])
        assert proc.returncode == 2 and words in proc.stderr, proc.stderr
    assert (other / "thesis.tex").read_text() == "precious" and not (tmp_path / "o").exists()
    old = write_deepmimo(_paths(["R", "RRT"]), None, tmp_path / "dm")  # an earlier export
    proc = run_cli(["run", "one-wall", *src, *SMALL, "--out", tmp_path / "o",
                    "--save-paths", old])
    assert proc.returncode == 0, proc.stderr
    got = load_deepmimo_paths(old, None, carrier_hz=60e9)
    assert len(got) == len(load_paths(SAMPLES / "wall_paths.npz"))
    assert (old / matrix_filename("inter_pos", 0, 0, 0)).is_file()  # single bounces: written
