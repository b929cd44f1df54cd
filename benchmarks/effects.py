"""Lens and sensor effects benchmark: milliseconds per frame for each effect alone and for
the whole `realistic` chain, on real rendered MiroCam frames (default colon scene), and the
default device look (the MiroCam preset's calibrated chain) in NumPy and as GL passes on this
machine's GL context (`--gl-chain`; the JPEG round trip is on the CPU in both). The last line
of output is JSON.

    python benchmarks/effects.py --frames 20 --gl-chain
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=20, help="frames rendered and timed (>= 2)")
    parser.add_argument("--gl-chain", action="store_true", help="also time the GL device chain")
    args = parser.parse_args()
    if args.frames < 2:
        raise SystemExit("--frames must be at least 2")

    from synth.config import load_config
    from synth.effects import EffectContext, apply_effects
    from synth.effects.context import EFFECT_ORDER
    from synth.effects.params import EffectsParams, realistic_params
    from synth.geometry.transforms import invert_pose
    from synth.io.camera_files import camera_from_meta, read_meta_json
    from synth.io.images import read_depth_exr, read_rgb_png
    from synth.io.poses import read_vrcaps_csv
    from synth.pipeline import render_sequence

    with tempfile.TemporaryDirectory() as tmp:
        cfg = load_config(None, [{"frames": args.frames, "out": tmp}])
        seq = render_sequence(cfg, progress=False)
        meta = read_meta_json(seq / "meta.json")
        camera = camera_from_meta(meta)
        _, poses = read_vrcaps_csv(seq / "Poses" / "colon_position_rotation.csv")
        frames = [(read_rgb_png(seq / "Frames" / f"image_{i:06d}.png"),
                   read_depth_exr(Path(seq) / "Pixelwise Depths" / f"depth_{i:06d}.exr")) for i in range(args.frames)]
    mask = camera.valid_pixels()
    realistic = realistic_params()
    off = EffectsParams()

    def run(params: EffectsParams) -> float:
        start = time.perf_counter()
        for i, (rgb, depth) in enumerate(frames[1:], start=1):
            ctx = EffectContext(frame_index=i, time_s=i / camera.fps, seed=0, depth=depth, camera=camera,
                                T_prev_from_cur=invert_pose(poses[i - 1]) @ poses[i], mask=mask,
                                depth_of_field_m=camera.depth_of_field_m)
            apply_effects(rgb, ctx, params)
        return (time.perf_counter() - start) / (len(frames) - 1) * 1e3

    run(realistic)  # warm-up: per-camera caches (ray grids)
    result = {"frames": args.frames, "size": [camera.width, camera.height], "ms_per_frame": {}}
    for name in EFFECT_ORDER:
        alone = dataclasses.replace(off, **{name: getattr(realistic, name)})
        result["ms_per_frame"][name] = round(run(alone), 2)
    result["ms_per_frame"]["all (realistic)"] = round(run(realistic), 2)
    result["ms_per_frame"]["none"] = round(run(off), 3)
    from synth.scene import build_scene

    scene = build_scene(cfg)
    default = scene.effects
    result["default_look"] = list(default.enabled)
    result["ms_per_frame"]["default look (numpy)"] = round(run(default), 2)
    if args.gl_chain:
        from synth.effects.apply import finish_effects
        from synth.render.frames import make_renderer

        renderer = make_renderer(scene)
        chain = renderer.device_chain(default, mask, camera)

        def run_gl() -> float:
            start = time.perf_counter()
            for i, (rgb, _) in enumerate(frames[1:], start=1):
                ctx = EffectContext(frame_index=i, time_s=i / camera.fps, seed=0, camera=camera, mask=mask)
                finish_effects(chain.apply(rgb, ctx), ctx, default)
            return (time.perf_counter() - start) / (len(frames) - 1) * 1e3

        run_gl()  # warm-up: shader compilation
        result["ms_per_frame"]["default look (gl)"] = round(run_gl(), 2)
        # agreement with the NumPy reference given the GL chain's own noise (what differs by driver)
        import numpy as np

        from synth.effects.apply import apply_linear_effects
        from synth.effects.noise import gl_noise_key, hash_normals

        worst, same = 0, []
        for i, (rgb, _) in enumerate(frames[1:], start=1):
            ctx = EffectContext(frame_index=i, time_s=i / camera.fps, seed=0, camera=camera, mask=mask)
            ref = apply_linear_effects(rgb, dataclasses.replace(
                ctx, normals=hash_normals(*mask.shape, gl_noise_key(0, i))), default)
            d = np.abs(chain.apply(rgb, ctx).astype(int) - ref.astype(int))
            worst, same = max(worst, int(d.max())), [*same, float((d == 0).mean())]
        result["gl_vs_numpy"] = {"max_abs_levels": worst, "min_share_identical": round(min(same), 5),
                                 "note": "effects 1-9 (no JPEG), the reference given the GL chain's noise"}
        result["gl"] = renderer.gl_info()
        renderer.close()
    print(json.dumps(result))


if __name__ == "__main__":
    main()
