"""The output folder is one atomic unit: kill -9, Ctrl-C, a full disk or a second run into
the same --out never leave a partial folder or a mix of two runs (mmfusion.io.output_dir).

Faults are injected deterministically: a wrapper around the CLI counts the files created
inside the run's temporary folder and, at the N-th, writes a few bytes of it and then
kills itself (SIGKILL), stops itself (SIGSTOP), interrupts itself (SIGINT) or raises the
OSError a full / read-only disk raises.
"""

from __future__ import annotations

import errno
import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import SMALL, run_cli
from mmfusion.errors import InputError
from mmfusion.io.output_dir import MARKER, atomic_output_dir, check_output_dir, read_marker

TINY = [*SMALL, "--set", "array.n_h=4", "--set", "array.n_v=4"]
LAST = 12  # with 11 run files, the 12th file created is the marker

WRAPPER = r"""
import errno, os, signal, sys, tempfile
after, act = int(os.environ["T_AFTER"]), os.environ["T_ACT"]
real, count = tempfile.mkstemp, [0]
def mkstemp(*a, **k):
    fd, name = real(*a, **k)
    if ".tmp-" in os.path.basename(str(k.get("dir", ""))):  # a file of the run's folder
        count[0] += 1
        if count[0] == after:
            if act == "kill":
                os.write(fd, b"partial")
                os.kill(os.getpid(), signal.SIGKILL)
            elif act == "stop":
                os.kill(os.getpid(), signal.SIGSTOP)
            elif act == "int":
                os.kill(os.getpid(), signal.SIGINT)
            elif act == "term":
                os.kill(os.getpid(), signal.SIGTERM)
            else:
                code = getattr(errno, act)
                raise OSError(code, os.strerror(code))
    return fd, name
tempfile.mkstemp = mkstemp
# as on a terminal: a shell that starts a job in the background hands it SIGINT ignored
signal.signal(signal.SIGINT, signal.default_int_handler)
from mmfusion.cli import main
sys.exit(main(sys.argv[1:]))
"""


def faulty(args, act: str, after: int, wait: bool = True, lock_wait_s: float | None = None):
    env = dict(os.environ, T_ACT=act, T_AFTER=str(after))
    if lock_wait_s is not None:
        env["MMFUSION_LOCK_WAIT_S"] = str(lock_wait_s)
    cmd = [sys.executable, "-c", WRAPPER, *map(str, args)]
    if not wait:
        return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300, check=False)


def snapshot(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def strays(parent: Path, name: str = "out") -> list[str]:
    return sorted(p.name for p in parent.iterdir()
                  if p.name.startswith(f".{name}.") and not p.name.endswith(".lock"))


def one_line_error(proc, code: int = 2) -> str:
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == code, proc.stderr
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    """A complete run (seed 1) into <tmp>/out, and the hashes of its files."""
    out = tmp_path_factory.mktemp("first") / "out"
    proc = run_cli(["run", "one-wall", *TINY, "--seed", "1", "--out", out])
    assert proc.returncode == 0, proc.stderr
    return out, snapshot(out)


def test_folder_holds_exactly_the_run_and_its_marker(first):
    out, snap = first
    assert len(snap) >= LAST and MARKER in snap
    assert read_marker(out)["kind"] == "run"
    assert strays(out.parent) == []


@pytest.mark.parametrize("after", [1, LAST])
def test_kill_9_while_writing_a_new_folder_leaves_no_folder(first, tmp_path, after):
    out = tmp_path / "out"
    proc = faulty(["run", "one-wall", *TINY, "--out", out], "kill", after)
    assert proc.returncode == -signal.SIGKILL
    assert not out.exists()
    assert len(strays(tmp_path)) == 1  # the dead run's temporary folder ...
    ok = run_cli(["run", "one-wall", *TINY, "--out", out])
    assert ok.returncode == 0, ok.stderr
    assert strays(tmp_path) == []  # ... is cleaned by the next writer
    assert len(snapshot(out)) == len(first[1])


def test_kill_9_while_replacing_keeps_the_old_result_whole(first, tmp_path):
    out, snap = first
    proc = faulty(["run", "one-wall", *TINY, "--seed", "2", "--out", out], "kill", 6)
    assert proc.returncode == -signal.SIGKILL
    assert snapshot(out) == snap  # every file still the old run's, none missing


@pytest.mark.parametrize("act, needle", [("ENOSPC", "No space left on device (ENOSPC)"),
                                         ("EACCES", "Permission denied (EACCES)"),
                                         ("EROFS", "(EROFS)")])
def test_disk_errors_on_a_new_folder_one_line_nothing_partial(tmp_path, act, needle):
    fresh = tmp_path / "out"
    line = one_line_error(faulty(["run", "one-wall", *TINY, "--out", fresh], act, 4))
    assert line.startswith("mmfusion: error: --out: cannot write") and needle in line
    assert not fresh.exists() and strays(tmp_path) == []


def test_full_disk_while_replacing_keeps_the_old_result(first):
    out, snap = first
    line = one_line_error(faulty(["run", "one-wall", *TINY, "--seed", "5", "--out", out],
                                 "ENOSPC", 9))
    assert "ENOSPC" in line
    assert snapshot(out) == snap and strays(out.parent) == []


def test_ctrl_c_while_writing_exit_130_nothing_partial(tmp_path):
    out = tmp_path / "out"
    line = one_line_error(faulty(["run", "one-wall", *TINY, "--out", out], "int", 3), 130)
    assert "interrupted" in line
    assert not out.exists() and strays(tmp_path) == []


def test_sigterm_ends_cleanly_with_143(tmp_path):
    """``kill PID`` mid-write: one line, exit 128 + 15, nothing partial left (pycolmap's
    own SIGTERM handler would print a C stack trace instead)."""
    out = tmp_path / "res"
    line = one_line_error(faulty(["run", "one-wall", *TINY, "--out", out], "term", 3), 143)
    assert "terminated (SIGTERM)" in line
    assert not out.exists() and strays(tmp_path) == []


def _wait_stopped(proc: subprocess.Popen, timeout: float = 240.0) -> None:
    """Block until ``proc`` is in state T (stopped); fails if it exits instead."""
    stat = Path(f"/proc/{proc.pid}/stat")
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        if stat.read_text().rsplit(")", 1)[1].split()[0] == "T":
            return
        time.sleep(0.02)
    raise AssertionError("the writer never reached the stop point")


def test_second_run_into_a_locked_folder_is_refused_then_first_completes(first, tmp_path):
    out = tmp_path / "out"
    a = faulty(["run", "one-wall", *TINY, "--seed", "7", "--out", out], "stop", 3, wait=False)
    try:
        _wait_stopped(a)  # A holds the lock, 2 files written into its temporary folder
        b = run_cli_env(["run", "one-wall", *TINY, "--seed", "8", "--out", out],
                        MMFUSION_LOCK_WAIT_S="0.2")
        line = one_line_error(b)
        assert "--out: another mmfusion process is writing" in line
        assert not out.exists()
    finally:
        os.kill(a.pid, signal.SIGCONT)
    _, err = a.communicate(timeout=300)
    assert a.returncode == 0, err
    assert "seed = 7" in (out / "config.toml").read_text()
    assert len(snapshot(out)) == len(first[1]) and strays(tmp_path) == []


def test_second_run_waits_for_the_lock_and_the_folder_is_never_a_mix(first, tmp_path):
    out = tmp_path / "out"
    a = faulty(["run", "one-wall", *TINY, "--seed", "7", "--out", out], "stop", 6, wait=False)
    _wait_stopped(a)
    b = subprocess.Popen([sys.executable, "-m", "mmfusion.cli", "run", "one-wall", *TINY,
                          "--seed", "8", "--out", str(out)],
                         env=dict(os.environ, MMFUSION_LOCK_WAIT_S="300"),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    os.kill(a.pid, signal.SIGCONT)
    a.communicate(timeout=300)
    assert a.returncode == 0
    _, err = b.communicate(timeout=300)
    assert b.returncode == 0, err
    assert "seed = 8" in (out / "config.toml").read_text()  # B committed after A, whole
    assert len(snapshot(out)) == len(first[1]) and strays(tmp_path) == []


def run_cli_env(args, **env):
    return subprocess.run([sys.executable, "-m", "mmfusion.cli", *map(str, args)],
                          env=dict(os.environ, **env), capture_output=True, text=True,
                          timeout=300, check=False)


# --- refusals before any work ---------------------------------------------------------


def test_a_folder_that_is_not_mmfusion_output_is_never_replaced(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    line = one_line_error(run_cli(["run", "one-wall", *TINY, "--out", out]))
    assert "not an mmfusion result" in line
    assert (out / "thesis.tex").read_text() == "precious" and len(list(out.iterdir())) == 1


def test_out_that_is_a_file_is_refused(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    assert "--out" in one_line_error(run_cli(["run", "one-wall", *TINY, "--out", f]))
    assert f.read_text() == "x"


def test_save_paths_pointing_at_a_folder_is_refused_up_front(tmp_path):
    loud = [a for a in SMALL if a != "--quiet"]  # off a terminal: one line per stage begun
    proc = run_cli(["run", "one-wall", *loud, "--out", tmp_path / "o", "--save-paths", tmp_path])
    line = one_line_error(proc)
    assert line.startswith("mmfusion: error: --save-paths:") and "is a folder" in line
    assert not (tmp_path / "o").exists()
    assert "mmfusion: codebook" not in proc.stderr  # refused before the run, not after it


def test_save_paths_inside_out_is_refused(tmp_path):
    out = tmp_path / "o"
    line = one_line_error(run_cli(["run", "one-wall", *TINY, "--out", out,
                                   "--save-paths", out / "p.npz"]))
    assert "--save-paths" in line and not out.exists()


def test_save_paths_written_with_the_folder(first, tmp_path):
    out, paths = tmp_path / "o", tmp_path / "deep" / "p.npz"
    proc = run_cli(["run", "one-wall", *TINY, "--out", out, "--save-paths", paths])
    assert proc.returncode == 0, proc.stderr
    assert paths.is_file() and len(snapshot(out)) == len(first[1])


@pytest.mark.parametrize("opt", ["--out", "--save-paths"])
def test_300_character_names_are_one_line(tmp_path, opt):
    long = tmp_path / ("x" * 300)
    args = ["--out", long] if opt == "--out" else ["--out", tmp_path / "o", "--save-paths", long]
    line = one_line_error(run_cli(["run", "one-wall", *TINY, *args]))
    assert line.startswith(f"mmfusion: error: {opt}:") and "ENAMETOOLONG" in line
    assert list(tmp_path.iterdir()) == []


# --- the context manager itself (in process) --------------------------------------------


def test_body_error_removes_the_temporary_and_keeps_the_old(tmp_path):
    out = tmp_path / "r"
    with atomic_output_dir(out, kind="bench") as tmp:
        (tmp / "a.txt").write_text("old")
    with pytest.raises(RuntimeError), atomic_output_dir(out, kind="bench") as tmp:
        (tmp / "a.txt").write_text("new")
        raise RuntimeError("boom")
    assert (out / "a.txt").read_text() == "old" and strays(tmp_path, "r") == []


def test_os_error_in_body_becomes_one_input_error(tmp_path):
    out = tmp_path / "r"
    with pytest.raises(InputError) as err, atomic_output_dir(out, kind="run"):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert err.value.field == "--out" and "ENOSPC" in err.value.rule
    assert not out.exists() and strays(tmp_path, "r") == []


def test_replace_needs_the_same_kind(tmp_path):
    out = tmp_path / "r"
    with atomic_output_dir(out, kind="bench") as tmp:
        (tmp / "a.txt").write_text("bench")
    with pytest.raises(InputError, match="'bench' result"):
        check_output_dir(out, kind="run")
    with pytest.raises(InputError, match="'bench' result"), atomic_output_dir(out, kind="run"):
        pass
    assert (out / "a.txt").read_text() == "bench"


def test_replace_swaps_whole_folders(tmp_path):
    out = tmp_path / "r"
    with atomic_output_dir(out, kind="run") as tmp:
        (tmp / "old-only.txt").write_text("1")
    with atomic_output_dir(out, kind="run") as tmp:
        (tmp / "new-only.txt").write_text("2")
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "new-only.txt"]


def test_lock_held_elsewhere_refuses_after_the_wait(tmp_path):
    import fcntl

    out = tmp_path / "r"
    fd = os.open(tmp_path / ".r.lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        with pytest.raises(InputError, match="another mmfusion process"), \
                atomic_output_dir(out, wait_s=0.0):
            pass
    finally:
        os.close(fd)
    assert not out.exists()


def test_long_folder_names_still_get_temporaries(tmp_path):
    out = tmp_path / ("y" * 250)
    with atomic_output_dir(out, kind="run") as tmp:
        (tmp / "f").write_text("1")
    assert (out / "f").read_text() == "1" and (out / MARKER).is_file()


def test_png16_saturates_far_and_infinite_depths(tmp_path):
    """16-bit mm PNG: 70 m and +inf saturate at 65535, NaN / 0 / negative are 0 (invalid)."""
    import cv2
    import numpy as np

    from mmfusion.io.atomic import write_png16_mm

    p = write_png16_mm(tmp_path / "d.png", np.array([[70.0, np.inf, np.nan, 1.2344, 0.0, -1.0]]))
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    assert img.dtype == np.uint16 and img.tolist() == [[65535, 65535, 0, 1234, 0, 0]]
