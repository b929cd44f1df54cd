"""Render benchmark: the default colon scene at MiroCam resolution, end to end.

Measures `synth render` (render, distortion, PNG + EXR + pose writes) for each worker count,
with per-stage milliseconds per frame and peak RSS, and a plain-pyrender baseline (stock PBR
shader, default 4x MSAA, whole mesh, same texture, same distortion and writers) on the same
mesh, so the speed-up is measured in one run. The last line of output is JSON.

    python benchmarks/render.py                       # 300 frames, workers 1 and 2
    python benchmarks/render.py --frames 20000 --workers 1 --memory   # RSS growth check
    python benchmarks/render.py --set camera=mirocam-fisheye --set effects.noise.enabled=true
    python benchmarks/render.py --look-cost --repeats 3 --workers 1,2   # default look vs plain

--look-cost also renders each worker count with every effect and the light control off (the
"plain" render: `--effects none --set light_control.enabled=false`), alternating with the
default runs, and reports the default look's extra cost per frame after setup (medians over
--repeats) beside the plain render's speed-up over the stock-pyrender loop.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import resource
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

# every effect and the light control off (`--effects none --set light_control.enabled=false`)
PLAIN = [*(f"effects.{name}.enabled=false" for name in (
    "vignetting", "defocus", "motion_blur", "chromatic_aberration", "sensor_blur", "noise", "exposure", "specular",
    "color_response", "compression")), "light_control.enabled=false"]


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _peak_rss_mb(who: int) -> float:
    return resource.getrusage(who).ru_maxrss / 1024.0


def _run_synth(frames: int, workers: int, memory: bool, sets: list[str], queue) -> None:
    from synth.config import load_config, parse_assignment
    from synth.pipeline import render_sequence
    from synth.profiling import StageTimer

    cfg_over = {"frames": frames}
    timer = StageTimer()
    trace: list[tuple[int, float]] = []
    stop = threading.Event()

    def sample() -> None:
        while not stop.wait(0.25):
            trace.append((timer.counts.get("disk", 0), _rss_mb()))

    sampler = threading.Thread(target=sample, daemon=True)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = load_config(None, [*(parse_assignment(a) for a in sets), dict(cfg_over, out=tmp)])
        sampler.start()
        start = time.perf_counter()
        render_sequence(cfg, progress=False, workers=workers, timer=timer)
        wall = time.perf_counter() - start
        stop.set()
        sampler.join()
    setup = timer.seconds.get("setup", 0.0)
    stages = {k: v for k, v in timer.milliseconds_per(frames).items() if k != "setup"}
    result = {
        "workers": workers,
        "frames": frames,
        "wall_s": round(wall, 2),
        "setup_s": round(setup, 2),
        "fps": round(frames / wall, 2),
        "fps_after_setup": round(frames / max(wall - setup, 1e-9), 2),
        "stages_ms_per_frame": {k: round(v, 2) for k, v in sorted(stages.items())},
        "stage_note": "per-frame stage times summed over workers (CPU-time-like when workers > 1)",
        "peak_rss_mb_main": round(_peak_rss_mb(resource.RUSAGE_SELF), 1),
        "peak_rss_mb_worker": round(_peak_rss_mb(resource.RUSAGE_CHILDREN), 1) if workers > 1 else None,
    }
    if memory:
        after_100 = [rss for n, rss in trace if n >= 100]
        if after_100:
            marks = sorted({100, *range(0, frames + 1, max(frames // 10, 1))} - {0})
            result["memory"] = {
                "rss_mb_at_100_frames": round(after_100[0], 1),
                "rss_mb_at_end": round(trace[-1][1], 1),
                "growth_pct": round(100 * (trace[-1][1] / after_100[0] - 1), 2),
                "rss_mb_by_frame": {m: round(next(r for n, r in trace if n >= m), 1)
                                    for m in marks if any(n >= m for n, _ in trace)},
            }
    queue.put(result)


def _run_baseline(frames: int, sets: list[str], queue) -> None:
    """Stock pyrender on the same mesh and texture: PBR shader, 4x MSAA, no chunks."""
    os.environ["PYOPENGL_PLATFORM"] = "egl"
    import numpy as np
    import pyrender

    from synth.config import load_config, parse_assignment
    from synth.geometry.transforms import cv_pose_to_gl
    from synth.io.atomic import atomic_write_bytes
    from synth.io.images import encode_depth_exr, encode_depth_png16, encode_rgb_png
    from synth.render.distortion import distort_depth, distort_rgb
    from synth.render.renderer import led_positions
    from synth.scene import build_scene

    cfg = load_config(None, [*(parse_assignment(a) for a in sets), {"frames": frames}])
    scene = build_scene(cfg)
    if len(scene.plan.views) != 1:
        raise SystemExit("the plain-pyrender baseline renders one pinhole view: use --baseline-frames 0 "
                         "for cube-face (fisheye) cameras")
    mesh, pin = scene.organ.mesh, scene.plan.views[0].pinhole
    material = pyrender.MetallicRoughnessMaterial(
        baseColorTexture=pyrender.Texture(source=scene.texture.albedo, source_channels="RGB"))
    prim = pyrender.Primitive(positions=mesh.vertices, normals=mesh.normals, texcoord_0=mesh.uv,
                              indices=mesh.faces, material=material)
    pr_scene = pyrender.Scene(ambient_light=[0.0] * 3)
    pr_scene.add(pyrender.Mesh([prim]))
    cam = pr_scene.add(pyrender.IntrinsicsCamera(pin.f, pin.f, pin.cx + 0.5, pin.cy + 0.5, 0.0005, 2.0))
    for p in led_positions(scene.camera.leds, cfg.lighting.ring_radius_m)[:4]:  # pyrender binds <= 4
        local = np.eye(4)
        local[:3, 3] = p * [1, -1, -1]
        pr_scene.add(pyrender.SpotLight(intensity=0.05, outerConeAngle=1.4), pose=local, parent_node=cam)
    renderer = pyrender.OffscreenRenderer(pin.width, pin.height)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        for i in range(frames):
            pr_scene.set_pose(cam, cv_pose_to_gl(scene.trajectory.poses[i]))
            rgb, depth = renderer.render(pr_scene)
            maps = scene.plan.maps
            rgb, depth = distort_rgb(rgb, maps), distort_depth(depth.astype(np.float32), maps)
            for name, blob in (("d.exr", encode_depth_exr(depth)), ("d.png", encode_depth_png16(depth, 1e-5)),
                               ("c.png", encode_rgb_png(rgb))):
                atomic_write_bytes(Path(tmp) / f"{i}{name}", blob)
        wall = time.perf_counter() - start
    renderer.delete()
    queue.put({"frames": frames, "wall_s": round(wall, 2), "fps": round(frames / wall, 2),
               "peak_rss_mb": round(_peak_rss_mb(resource.RUSAGE_SELF), 1)})


def _in_child(target, *args):
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=target, args=(*args, queue))
    proc.start()
    result = queue.get()
    proc.join()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    parser.add_argument("--baseline-frames", type=int, default=60, help="0 skips the baseline")
    parser.add_argument("--memory", action="store_true", help="trace RSS (compare frame 100 with the end)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="scenes.yaml override for both runs, e.g. camera=mirocam-fisheye")
    parser.add_argument("--look-cost", action="store_true",
                        help="also render with every effect and the light control off, and compare")
    parser.add_argument("--repeats", type=int, default=1, help="alternated repeats of each run (medians)")
    args = parser.parse_args()
    out = {"cpu_count": os.cpu_count(), "settings": args.set, "runs": []}
    plain_sets = [*args.set, *PLAIN]
    for w in [int(x) for x in args.workers.split(",")]:
        runs, plain = [], []
        for _ in range(max(args.repeats, 1)):
            runs.append(_in_child(_run_synth, args.frames, w, args.memory, args.set))
            print(json.dumps(runs[-1]), file=sys.stderr)
            if args.look_cost:
                plain.append(_in_child(_run_synth, args.frames, w, False, plain_sets))
                print(json.dumps({"plain": plain[-1]}), file=sys.stderr)
        run = sorted(runs, key=lambda r: r["fps_after_setup"])[len(runs) // 2]  # the median run
        run["fps_after_setup_all"] = [r["fps_after_setup"] for r in runs]
        if args.look_cost:
            fps_plain = float(np.median([r["fps_after_setup"] for r in plain]))
            fps_default = float(np.median([r["fps_after_setup"] for r in runs]))
            run["plain"] = sorted(plain, key=lambda r: r["fps_after_setup"])[len(plain) // 2]
            run["plain"]["fps_after_setup_all"] = [r["fps_after_setup"] for r in plain]
            run["default_look_cost_pct"] = round(100.0 * (fps_plain / fps_default - 1.0), 1)
        out["runs"].append(run)
    if args.baseline_frames:
        out["baseline"] = _in_child(_run_baseline, args.baseline_frames, args.set)
        print(json.dumps(out["baseline"]), file=sys.stderr)
        best = max(r["fps_after_setup"] for r in out["runs"])
        out["speedup_vs_baseline"] = round(best / out["baseline"]["fps"], 2)
        if args.look_cost:
            best_plain = max(r["plain"]["fps_after_setup"] for r in out["runs"])
            out["plain_speedup_vs_baseline"] = round(best_plain / out["baseline"]["fps"], 2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
