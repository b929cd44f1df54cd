"""`synth render` under faults, with the stand-in renderer (tests/fakes.py, no GL): a full disk
(simulated in the parent and in a worker; a real small tmpfs where this machine may mount one),
damaged frames found by --resume, a failed render's folder, kill -9 and SIGTERM of the parent,
two renders into one folder, and a worker failing before its first frame.

Each run that must end by itself runs in a subprocess with a timeout: a hang (the parent
waiting at exit for a queue's feeder thread) shows only when the interpreter exits."""

from __future__ import annotations

import filecmp
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from synth.config import load_config
from synth.errors import ConfigError
from synth.io.images import encode_rgb_png
from synth.scene import build_scene
from synth.sequence.dirs import prepare_render_dir
from synth.sequence.layout import LOCK_FILE, SequenceLayout
from synth.sequence.lock import SequenceLock, SequenceLockedError, lock_holder
from synth.sequence.meta import stream_options
from synth.sequence.verify import file_problem, scan_frames
from tests.paths import REPO

NAME = "colon_mirocam_seed0005"
FRAMES = 40
SMALL = ["--seed", "5", "--set", "texture.height_px=64", "--set", "texture.width_px=128",
         "--set", "texture.texel_size_m=0.00256", "--effects", "none", "--no-progress"]
CLI = "import sys; from tests.fakes import fake_cli; sys.exit(fake_cli(sys.argv[1:]))"
STOPPED = "synth: stopped by SIGTERM; rerun with --resume to finish"


def _args(out: Path, frames: int = FRAMES, workers: int = 2, extra: tuple[str, ...] = ()) -> list[str]:
    return [sys.executable, "-c", CLI, "render", "--frames", str(frames), "--out", str(out), *SMALL,
            "--workers", str(workers), *extra]


def _env(**faults: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("FAKE_")}
    return {**env, **faults}


def _synth(out: Path, frames: int = FRAMES, workers: int = 2, extra: tuple[str, ...] = (), timeout: float = 90,
           **faults: str) -> tuple[subprocess.CompletedProcess, float]:
    """`synth render` with the stand-in renderer in a subprocess: (result, seconds)."""
    t0 = time.monotonic()
    res = subprocess.run(_args(out, frames, workers, extra), capture_output=True, text=True, cwd=REPO,
                         env=_env(**faults), timeout=timeout)
    return res, time.monotonic() - t0


def _files(root: Path) -> list[Path]:
    return sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())


def _same_files(a: Path, b: Path) -> None:
    assert _files(a) == _files(b)
    differ = [rel for rel in _files(a) if not filecmp.cmp(a / rel, b / rel, shallow=False)]
    assert not differ, differ


def _status(root: Path) -> str:
    return json.loads((root / "meta.json").read_text())["status"]


def _one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    return lines[0]


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The uninterrupted render every interrupted one must equal, byte for byte."""
    out = tmp_path_factory.mktemp("reference")
    res, _ = _synth(out)
    assert res.returncode == 0, res.stderr
    return out / NAME


# --- process tree (psutil where installed, else /proc) ---------------------------------------

needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process tree from /proc")


def _children(pid: int) -> list[int]:
    """Pids of the processes whose parent is `pid` (the render workers, the resource tracker)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pids: list[int]) -> list[int]:
    """Those of `pids` still running (a zombie waiting for its reaper does not run)."""
    left = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            left.append(pid)
    return left


def _start_slow_render(out: Path, frames: int = 200, delay_s: float = 0.1) -> tuple[subprocess.Popen, list[int]]:
    """A 2-worker render that takes a while; returns once its spawned worker renders frames,
    with the parent's children (worker and resource tracker)."""
    proc = subprocess.Popen(_args(out, frames), cwd=REPO, env=_env(FAKE_RENDER_DELAY_S=str(delay_s)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    frames_dir = out / NAME / "Frames"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        kids = _children(proc.pid)
        cmdlines = [Path(f"/proc/{k}/cmdline").read_bytes() for k in kids if Path(f"/proc/{k}/cmdline").exists()]
        if (any(b"spawn_main" in c for c in cmdlines) and frames_dir.is_dir()
                and len(list(frames_dir.glob("image_*.png"))) >= 12):
            return proc, kids
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the render did not start its worker in 60 s")


# --- full disk --------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("where", ["parent", "worker"])
def test_a_full_disk_ends_the_render_with_one_line_and_resume_completes_it(where, reference, tmp_path):
    out = tmp_path / "o"
    # the parent renders slowly enough for the spawned worker to claim frames (and fail writing them);
    # 0.1 s per frame let the parent finish all 40 before the worker started on a loaded machine
    res, seconds = _synth(out, FAKE_DISK_FULL=f"{where}:6", FAKE_RENDER_DELAY_S="0.25")
    line = _one_line(res.stderr)
    assert res.returncode == 2, res.stderr
    assert line.startswith("synth: error: disk full") and f"of {FRAMES} frames written" in line
    assert "rerun with --resume" in line
    assert seconds < 30
    seq = out / NAME
    assert _status(seq) == "rendering" and not (seq / LOCK_FILE).exists() and not list(seq.rglob(".tmp-*"))
    res, _ = _synth(out, extra=("--resume",))  # space freed: no fault any more
    assert res.returncode == 0, res.stderr
    _same_files(seq, reference)


def _mount_tmpfs(path: Path, size: str) -> bool:
    if not sys.platform.startswith("linux") or os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    path.mkdir(parents=True, exist_ok=True)
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


def test_a_really_full_disk_on_a_small_tmpfs(reference, tmp_path):
    """40 frames need ~19 MB; an 8 MB tmpfs fills up half way through."""
    out = tmp_path / "tmpfs"
    if not _mount_tmpfs(out, "8m"):
        pytest.skip("cannot mount a tmpfs here (needs root on Linux)")
    try:
        res, seconds = _synth(out)
        line = _one_line(res.stderr)
        assert res.returncode == 2 and "disk full" in line and "--resume" in line, res.stderr
        assert seconds < 30
        assert subprocess.run(["mount", "-o", "remount,size=64m", str(out)]).returncode == 0  # space freed
        res, _ = _synth(out, extra=("--resume",))
        assert res.returncode == 0, res.stderr
        _same_files(out / NAME, reference)
    finally:
        subprocess.run(["umount", "-l", str(out)], capture_output=True)


# --- resume verifies what it keeps ------------------------------------------------------------

def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])


def test_resume_renders_truncated_frames_again_and_says_how_many(reference, tmp_path):
    seq = tmp_path / "o" / NAME
    shutil.copytree(reference, seq)
    _truncate(seq / "Frames" / "image_000007.png")
    _truncate(seq / "Pixelwise Depths" / "depth_000031.exr")
    assert _status(seq) == "complete"
    res, _ = _synth(seq.parent, extra=("--resume",))
    assert res.returncode == 0, res.stderr
    line = _one_line(res.stderr)
    assert f"{FRAMES - 2} of {FRAMES} frames kept, 2 to render (2 damaged" in line
    assert "Frames/image_000007.png: truncated" in line and "depth_000031.exr: truncated" in line
    _same_files(seq, reference)


def test_frame_checks_find_each_kind_of_damage(reference, tmp_path):
    seq = tmp_path / NAME
    shutil.copytree(reference, seq)
    cfg = load_config(None, [{"frames": FRAMES, "seed": 5, "texture": {"height_px": 64, "width_px": 128,
                                                                       "texel_size_m": 0.00256}}])
    scene = build_scene(cfg)
    shape = scene.plan.maps.valid.shape
    layout = SequenceLayout(seq, cfg.organ)

    def scan():
        return scan_frames(layout, stream_options(cfg, False), FRAMES, shape, cfg.output.depth_png_unit_m)

    clean = scan()
    assert clean.kept == list(range(FRAMES)) and not clean.missing and not clean.damaged
    for p in sorted(seq.rglob("*_0000[0-3]*")):
        size = p.stat().st_size
        assert file_problem(p, size, shape)[0] is None, p
    _truncate(layout.rgb(1))
    layout.depth_png(2).write_bytes(layout.depth_png(2).read_bytes() + b"junk")  # damaged end
    layout.depth_exr(3).write_bytes(layout.depth_exr(3).read_bytes()[:-100])
    layout.rgb(4).write_bytes(encode_rgb_png(np.zeros((8, 8, 3), np.uint8)))  # wrong size
    layout.rgb(5).write_bytes(b"")
    layout.depth_png(6).write_bytes(layout.rgb(6).read_bytes())  # whole, but an RGB PNG where 16-bit depth belongs
    layout.rgb(8).unlink()
    found = scan()
    assert sorted(found.damaged) == [1, 2, 3, 4, 5, 6] and found.missing == [8], found.damaged
    assert "8x8 pixels" in found.damaged[4] and "empty" in found.damaged[5] and "bit depth" in found.damaged[6]
    assert found.todo == [1, 2, 3, 4, 5, 6, 8]


def test_the_frames_written_last_are_decoded_in_full(reference, tmp_path):
    """A file whose header and end are intact but whose pixel data is not is found among the
    frames written last (decoded in full)."""
    seq = tmp_path / NAME
    shutil.copytree(reference, seq)
    cfg = load_config(None, [{"frames": FRAMES, "seed": 5, "texture": {"height_px": 64, "width_px": 128,
                                                                       "texel_size_m": 0.00256}}])
    shape = build_scene(cfg).plan.maps.valid.shape
    layout = SequenceLayout(seq, cfg.organ)
    path = layout.rgb(12)
    data = bytearray(path.read_bytes())
    data[60:200] = b"\xff" * 140  # inside the IDAT chunk: the zlib stream is broken, the end is intact
    path.write_bytes(bytes(data))
    now = time.time()
    for p in seq.rglob("*"):
        os.utime(p, (now - 100, now - 100))
    for p in layout.frame_files(stream_options(cfg, False), 12, FRAMES):
        os.utime(p, (now, now))  # the last frame written
    found = scan_frames(layout, stream_options(cfg, False), FRAMES, shape, cfg.output.depth_png_unit_m)
    assert list(found.damaged) == [12] and "does not decode" in found.damaged[12]


# --- a failed render's folder -----------------------------------------------------------------

@pytest.mark.slow
def test_a_failed_render_leaves_a_folder_that_resume_and_overwrite_accept(reference, tmp_path):
    out = tmp_path / "o"
    res, _ = _synth(out, FAKE_DISK_FULL="parent:0")  # fails at the first frame file
    assert res.returncode == 2, res.stderr
    seq = out / NAME
    assert _status(seq) == "rendering"
    res, _ = _synth(out)
    assert res.returncode == 2 and "use --overwrite or --resume" in _one_line(res.stderr)
    backup = tmp_path / "backup"
    shutil.copytree(seq, backup)
    res, _ = _synth(out, extra=("--resume",))
    assert res.returncode == 0, res.stderr
    _same_files(seq, reference)
    shutil.rmtree(seq)
    shutil.copytree(backup, seq)
    res, _ = _synth(out, extra=("--overwrite",))
    assert res.returncode == 0, res.stderr
    _same_files(seq, reference)


def test_folders_this_tool_started_without_meta_json_are_accepted(tmp_path):
    cfg = load_config(None, [{"frames": 3, "seed": 5, "out": str(tmp_path)}])
    root = tmp_path / cfg.sequence_name
    root.mkdir()
    (root / LOCK_FILE).write_text("999999999 host\n")  # a render killed before its first file
    (root / ".tmp-meta.1-2.json").write_text("{")
    prepare_render_dir(cfg, False, False)  # counts as empty
    (root / "cam.txt").write_text("1 0 0\n0 1 0\n0 0 1\n")  # an earlier version's failed render
    (root / "Poses").mkdir()
    for overwrite, resume in ((True, False), (False, True)):
        prepare_render_dir(cfg, overwrite, resume)
    (root / "Frames").mkdir()
    (root / "Frames" / "image_000000.png").write_bytes(b"x")
    prepare_render_dir(cfg, True, False)
    with pytest.raises(ConfigError, match="no meta.json"):  # frames of unknown settings: not resumed
        prepare_render_dir(cfg, False, True)
    (root / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="no meta.json"):  # not only this tool's files: refused
        prepare_render_dir(cfg, True, False)


# --- the parent killed or terminated ----------------------------------------------------------

@pytest.mark.slow
@needs_proc
def test_a_killed_parent_leaves_no_worker_and_resume_completes(reference, tmp_path):
    out = tmp_path / "o"
    proc, kids = _start_slow_render(out)
    assert len(kids) >= 2  # the render worker and multiprocessing's resource tracker
    proc.kill()
    proc.communicate()
    time.sleep(2.0)
    assert not _alive(kids), [Path(f"/proc/{k}/cmdline").read_bytes() for k in _alive(kids)]
    seq = out / NAME
    assert (seq / LOCK_FILE).exists()  # a stale lock, taken over by the resume
    res, _ = _synth(out, frames=200, extra=("--resume",))
    assert res.returncode == 0, res.stderr
    assert not (seq / LOCK_FILE).exists() and _status(seq) == "complete"


@needs_proc
def test_sigterm_is_handled_like_ctrl_c(tmp_path):
    out = tmp_path / "o"
    proc, kids = _start_slow_render(out)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 10
    assert proc.returncode == 143 and _one_line(stderr) == STOPPED
    time.sleep(2.0)
    assert not _alive(kids)
    seq = out / NAME
    assert _status(seq) == "rendering" and not (seq / LOCK_FILE).exists()


# --- one render per folder --------------------------------------------------------------------

@pytest.mark.slow
@needs_proc
def test_a_second_render_into_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "o"
    proc, _ = _start_slow_render(out, delay_s=0.3)  # 30 s uninterrupted: longer than the three refusals
    try:
        for extra in (("--resume",), ("--overwrite",), ()):
            res, _ = _synth(out, frames=200, extra=extra)
            line = _one_line(res.stderr)
            assert res.returncode == 2 and f"being rendered by another synth process (pid {proc.pid})" in line, line
    finally:
        proc.terminate()
        proc.communicate(timeout=30)
    assert proc.returncode == 143  # SIGTERM: 128 + 15


def test_a_stale_lock_is_taken_over(reference, tmp_path):
    seq = tmp_path / "o" / NAME
    shutil.copytree(reference, seq)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (seq / LOCK_FILE).write_text(f"{dead.stdout.strip()} {os.uname().nodename}\n")
    assert lock_holder(seq) is None
    res, _ = _synth(seq.parent, extra=("--resume",))
    assert res.returncode == 0, res.stderr
    assert not (seq / LOCK_FILE).exists()
    _same_files(seq, reference)


def test_the_lock_is_exclusive_and_released(tmp_path):
    root = tmp_path / "seq"
    with SequenceLock(root):
        assert lock_holder(root) == f"pid {os.getpid()}"
        with pytest.raises(SequenceLockedError, match=f"pid {os.getpid()}"):
            SequenceLock(root).acquire()
    assert lock_holder(root) is None and not (root / LOCK_FILE).exists()
    with SequenceLock(root):  # free again
        pass


# --- a worker failing before its first frame ---------------------------------------------------

@needs_proc
def test_a_worker_failing_before_its_first_frame_ends_the_run_at_once(tmp_path):
    out = tmp_path / "o"
    # uninterrupted, the parent alone would take 200 x 0.3 s = 60 s; it ends in a few seconds
    # on an idle machine, and the limit leaves room for a loaded one (spawning a worker took
    # more than 12 s beside a training run on these 2 cores)
    proc = subprocess.Popen(_args(out, 200), cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env(FAKE_RENDER_DELAY_S="0.3", FAKE_FAIL_IN_WORKER="1"))
    t0 = time.monotonic()
    kids: set[int] = set()
    while proc.poll() is None and time.monotonic() - t0 < 90:
        kids |= set(_children(proc.pid))
        time.sleep(0.05)
    _, stderr = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 40, stderr
    assert proc.returncode != 0 and "render worker failed: RuntimeError: the fake worker's renderer failed" in stderr
    time.sleep(2.0)
    assert not _alive(sorted(kids))
    assert _status(out / NAME) == "rendering"
