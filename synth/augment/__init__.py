"""`synth augment`: derive a new sequence from a rendered one (EndoSLAM-style augmentations).

The new folder has the same layout as `synth render` writes (Frames/, Pixelwise Depths/,
Masks/ when present, Poses/, cam.txt, meta.json), with the intrinsics, the distortion, the
frame rate and the pose files rewritten consistently. Operations, applied in the fixed
order APPLY_ORDER whatever the order on the command line:

  fps FPS        keep every k-th frame, k = source_fps / FPS (an integer); new frame i is source
                 frame i*k, pose row i is source row i*k, time = i / FPS.
  fisheye S      S in (0, 1]: resample into a camera with stronger barrel distortion, exactly:
                 every output pixel goes through new-camera unproject -> source-camera project
                 (RGB bilinear, depth and masks nearest, so values stay exact and aligned).
                 The new OpenCV model is the source's with k1 += dk1, dk1 = -S * dk1_max, where
                 dk1_max is the largest extra barrel k1 that keeps the model one-to-one out to
                 1.05x the frame's farthest corner ray (radial slope >= 5 % of the centre's);
                 fx, fy (and skew) are scaled by m = rho_c / (rho_c + dk1 r_c^3) (rho_c, r_c:
                 distorted and undistorted normalised radius of that corner) so the corner keeps
                 its ray: the frame stays filled, the centre is magnified by m and the periphery
                 compressed. OpenCV-model sources only.
  resize W|WxH   new size (W alone keeps the aspect ratio): K scaled exactly, with sx = W'/W,
                 sy = H'/H: fx*sx, skew*sx, fy*sy, cx' = (cx + 0.5) sx - 0.5, cy' likewise;
                 RGB cv2.INTER_AREA; depth and masks nearest (the source pixel containing the
                 output pixel's centre).
  vignette F     lens vignetting with corner factor F (synth.effects vignetting).
  dof N,F[,C]    depth-dependent defocus for the in-focus range [N, F] metres, CoC C px at
                 the limits (default 2) (synth.effects defocus).
  blur K[,S[,R]] Gaussian blur of the 8-bit RGB frame as in EndoSLAM's blur script: kernel
                 K x K (odd), sigma S px (0 or omitted: OpenCV's default for K), applied R
                 times (default 1); "7,20,5" = 7x7 kernel, sigma 20 px, 5 passes. Pixels outside
                 the content mask are excluded from the average and stay black.

Which per-frame streams are carried comes from the stream list (`synth.sequence.STREAMS`,
field `carry`): depth (PNG and EXR), masks and normals are copied byte for byte when no
geometric op (fisheye, resize) is given, and resampled nearest-neighbour otherwise (every
value is a source value); flow is dropped (it depends on pixel coordinates and frame pairs)
and listed in meta.json's `augmentation.dropped_files`. Every op is validated before anything
is written; files are written atomically.

Modules: `ops` (operations, parsing, CLI arguments), `plan` (frame stride, new camera, remaps),
`frames` (read / process / write one frame), `run` (source checks, meta.json, `augment_sequence`).
"""

from synth.augment.ops import APPLY_ORDER, AugmentOps, BlurOp, DofOp, add_augment_arguments, ops_from_args, parse_ops
from synth.augment.plan import fisheye_camera, fps_stride, resize_intrinsics
from synth.augment.run import augment_sequence, run_augment

__all__ = [
    "APPLY_ORDER", "AugmentOps", "BlurOp", "DofOp", "add_augment_arguments", "augment_sequence", "fisheye_camera",
    "fps_stride", "ops_from_args", "parse_ops", "resize_intrinsics", "run_augment",
]
