"""On-disk layout of one rendered sequence (VR-Caps folder and file names), format version.

The one place that knows the folder and file names: the per-frame files come from the stream
list (`synth.sequence.streams.STREAMS`), the per-sequence files are named here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from synth.sequence.streams import STREAMS, StreamOptions, frame_streams, stream

FORMAT = "endosynth-sequence"
# 2: camera model block (opencv | kannala-brandt | scaramuzza), image circles, masks, rig streams.
# 3: light control (per-frame gains in frames.csv), domain, device response defaults.
FORMAT_VERSION = 3
BACK_STREAM_DIR = "BackCamera"  # a two-camera rig's backward-looking stream: a sequence folder inside
POSES_DIR = "Poses"
TUM_FILE = "trajectory_tum.txt"
FRAMES_CSV = "frames.csv"
CAM_TXT = "cam.txt"
META_JSON = "meta.json"
# Held (flock) by the process rendering into the folder, with its pid; removed when it ends.
# Not a file of the sequence: left behind only by a killed render, and taken over by the next.
LOCK_FILE = ".synth-render.lock"


def poses_csv_name(organ: str) -> str:
    """The VR-Caps pose file's name: <organ>_position_rotation.csv."""
    return f"{organ}_position_rotation.csv"


@dataclass(frozen=True)
class SequenceLayout:
    """Paths of every file of a sequence rooted at `root` for organ `organ`."""

    root: Path
    organ: str

    def frame_path(self, name: str, i: int) -> Path:
        """File of stream `name` (see STREAMS) for frame `i`."""
        return stream(name).path(self.root, i)

    def stream_dir(self, name: str) -> Path:
        return self.root / stream(name).folder

    @property
    def frames_dir(self) -> Path:
        return self.stream_dir("rgb")

    @property
    def depth_dir(self) -> Path:
        return self.stream_dir("depth_png")

    @property
    def masks_dir(self) -> Path:
        return self.stream_dir("mask")

    @property
    def normals_dir(self) -> Path:
        return self.stream_dir("normals")

    @property
    def flow_dir(self) -> Path:
        return self.stream_dir("flow")

    @property
    def poses_dir(self) -> Path:
        return self.root / POSES_DIR

    def rgb(self, i: int) -> Path:
        return self.frame_path("rgb", i)

    def depth_png(self, i: int) -> Path:
        return self.frame_path("depth_png", i)

    def depth_exr(self, i: int) -> Path:
        return self.frame_path("depth_exr", i)

    def mask(self, i: int) -> Path:
        return self.frame_path("mask", i)

    def normals(self, i: int) -> Path:
        return self.frame_path("normals", i)

    def flow(self, i: int) -> Path:
        """Forward optical flow from frame i to frame i + 1."""
        return self.frame_path("flow", i)

    @property
    def poses_csv(self) -> Path:
        return self.poses_dir / poses_csv_name(self.organ)

    @property
    def tum(self) -> Path:
        return self.poses_dir / TUM_FILE

    @property
    def frames_csv(self) -> Path:
        """Per-frame table (light control gain and luminance), see synth.io.frame_table."""
        return self.root / FRAMES_CSV

    @property
    def cam_txt(self) -> Path:
        return self.root / CAM_TXT

    @property
    def meta(self) -> Path:
        return self.root / META_JSON

    @property
    def lock(self) -> Path:
        """The render lock (synth.sequence.lock)."""
        return self.root / LOCK_FILE

    def back(self) -> SequenceLayout:
        """The layout of a rig's back stream inside this sequence."""
        return SequenceLayout(self.root / BACK_STREAM_DIR, self.organ)

    def frame_files(self, options: StreamOptions, i: int, frames: int) -> list[Path]:
        """Every file frame `i` of a `frames`-frame sequence has with these stream options."""
        return [s.path(self.root, i) for s in frame_streams(options, i, frames)]

    def file_patterns(self) -> dict[str, str]:
        """meta.json's `files` block: every pattern relative to the sequence folder."""
        return {
            **{s.name: s.pattern() for s in STREAMS},
            "poses_csv": f"{POSES_DIR}/{poses_csv_name(self.organ)}",
            "tum": f"{POSES_DIR}/{TUM_FILE}",
            "cam": CAM_TXT,
            "frames_csv": FRAMES_CSV,
        }
