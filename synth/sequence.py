"""On-disk layout of one rendered sequence (VR-Caps folder and file names)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

FORMAT = "endosynth-sequence"
# 2: camera model block (opencv | kannala-brandt | scaramuzza), image circles, masks, rig streams.
# 3: light control (per-frame gains in frames.csv), domain, device response defaults.
FORMAT_VERSION = 3
INDEX_WIDTH = 6  # sortable up to 1,000,000 frames


@dataclass(frozen=True)
class SequenceLayout:
    """Paths of every file of a sequence rooted at `root` for organ `organ`."""

    root: Path
    organ: str

    @property
    def frames_dir(self) -> Path:
        return self.root / "Frames"

    @property
    def depth_dir(self) -> Path:
        return self.root / "Pixelwise Depths"

    @property
    def poses_dir(self) -> Path:
        return self.root / "Poses"

    @property
    def masks_dir(self) -> Path:
        return self.root / "Masks"

    def mask(self, i: int) -> Path:
        return self.masks_dir / f"mask_{i:0{INDEX_WIDTH}d}.png"

    @property
    def normals_dir(self) -> Path:
        return self.root / "Normals"

    def normals(self, i: int) -> Path:
        return self.normals_dir / f"normal_{i:0{INDEX_WIDTH}d}.png"

    @property
    def flow_dir(self) -> Path:
        return self.root / "Flow"

    def flow(self, i: int) -> Path:
        """Forward optical flow from frame i to frame i + 1."""
        return self.flow_dir / f"flow_{i:0{INDEX_WIDTH}d}.png"

    def rgb(self, i: int) -> Path:
        return self.frames_dir / f"image_{i:0{INDEX_WIDTH}d}.png"

    def depth_png(self, i: int) -> Path:
        return self.depth_dir / f"aov_image_{i:0{INDEX_WIDTH}d}.png"

    def depth_exr(self, i: int) -> Path:
        return self.depth_dir / f"depth_{i:0{INDEX_WIDTH}d}.exr"

    @property
    def poses_csv(self) -> Path:
        return self.poses_dir / f"{self.organ}_position_rotation.csv"

    @property
    def tum(self) -> Path:
        return self.poses_dir / "trajectory_tum.txt"

    @property
    def frames_csv(self) -> Path:
        """Per-frame table (light control gain and luminance), see synth.io.frame_table."""
        return self.root / "frames.csv"

    @property
    def cam_txt(self) -> Path:
        return self.root / "cam.txt"

    @property
    def meta(self) -> Path:
        return self.root / "meta.json"

    def frame_files(self, i: int, with_exr: bool = True, with_mask: bool = False) -> list[Path]:
        files = [self.rgb(i), self.depth_png(i)]
        return files + [self.depth_exr(i)] * with_exr + [self.mask(i)] * with_mask

    def file_patterns(self) -> dict[str, str]:
        w = INDEX_WIDTH
        return {
            "rgb": f"Frames/image_{{index:0{w}d}}.png",
            "depth_png": f"Pixelwise Depths/aov_image_{{index:0{w}d}}.png",
            "depth_exr": f"Pixelwise Depths/depth_{{index:0{w}d}}.exr",
            "mask": f"Masks/mask_{{index:0{w}d}}.png",
            "normals": f"Normals/normal_{{index:0{w}d}}.png",
            "flow": f"Flow/flow_{{index:0{w}d}}.png",
            "poses_csv": str(self.poses_csv.relative_to(self.root)),
            "tum": str(self.tum.relative_to(self.root)),
            "cam": "cam.txt",
            "frames_csv": "frames.csv",
        }
