"""One-picture summary of a rendered sequence: the organ and trajectory in 3D beside a contact sheet.

`preview_sequence` writes one PNG. Left, two off-screen pyvista views (`view3d`): the whole
organ (semi-transparent) with the camera path, and a cut-away close-up around the path with
the camera frustums of the sampled frames. Right, the contact sheet (`sheet`), per sampled
frame: RGB, z-depth (log colour scale, shared by all rows), surface normals computed from the
depth (`synth.ground_truth.normals_from_depth`) and, where the sequence has masks, the masks
over the frame (`colour`). Each row's colour tag matches its frustum in the 3D views.

The sequence is read with `synth.sequence.open_sequence`, and its camera is the one stored in
meta.json (after `synth augment --resize`, randomization or a rig: the camera the frames were
taken with); only the organ mesh is rebuilt from meta.json's config. pyvista is the optional
`viz` dependency (see `synth.preview.view3d` for headless rendering).
"""

from synth.preview.colour import (
    BACKGROUND,
    MASK_PALETTE,
    ROW_COLOURS,
    TEXT,
    colorize_depth,
    colorize_mask,
    colorize_normals,
    depth_range,
)
from synth.preview.run import add_preview_arguments, preview_sequence, run_preview
from synth.preview.sheet import FONT, contact_sheet, pick_frames
from synth.preview.view3d import frustum_lines, organ_mesh, render_3d

__all__ = ["BACKGROUND", "FONT", "MASK_PALETTE", "ROW_COLOURS", "TEXT", "add_preview_arguments", "colorize_depth",
           "colorize_mask", "colorize_normals", "contact_sheet", "depth_range", "frustum_lines", "organ_mesh",
           "pick_frames", "preview_sequence", "render_3d", "run_preview"]
