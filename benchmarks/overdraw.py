"""Overdraw benchmark: fragments shaded per covered render pixel, default colon at MiroCam size.

Wraps the endoscope renderer's forward pass in a GL_SAMPLES_PASSED query (occlusion culling
off, since its own queries use the same target; the chunks it culls are hidden anyway) and
divides by the render pixels that hold a surface. Near 1.0 means each visible pixel is shaded
about once (front-to-back order with early depth rejection), so a depth pre-pass cannot pay.
The last line of output is JSON.

    python benchmarks/overdraw.py --frames 400 --every 4
"""

from __future__ import annotations

import argparse
import json
import os
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=400, help="trajectory length")
    ap.add_argument("--every", type=int, default=4, help="render every k-th frame")
    args = ap.parse_args()
    os.environ.setdefault("LP_NUM_THREADS", "0")  # rasterise in this thread

    import numpy as np

    from synth.config import load_config
    from synth.render.frames import make_renderer
    from synth.scene import build_scene

    scene = build_scene(load_config(None, [{"frames": args.frames}]))
    renderer = make_renderer(scene)
    from OpenGL import GL  # after the renderer chose the GL platform

    gl = renderer._offscreen._renderer
    gl.occlusion = None
    query = GL.glGenQueries(1)
    query = int(np.ravel(query)[0])
    cls = type(gl)
    sorted_nodes, read_back = cls._sorted_mesh_nodes, cls._read_main_framebuffer
    shaded: list[int] = []

    def begin(self, pr_scene):
        nodes = sorted_nodes(self, pr_scene)  # called right after the clear
        GL.glBeginQuery(GL.GL_SAMPLES_PASSED, query)
        return nodes

    def end(self, pr_scene, flags):
        GL.glEndQuery(GL.GL_SAMPLES_PASSED)
        shaded.append(int(GL.glGetQueryObjectuiv(query, GL.GL_QUERY_RESULT)))
        return read_back(self, pr_scene, flags)

    cls._sorted_mesh_nodes, cls._read_main_framebuffer = begin, end
    covered, render_px = [], 0
    start = time.perf_counter()
    for i in range(0, args.frames, args.every):
        depth = renderer.render(scene.trajectory.poses[i])["depth"]
        covered.append(int((depth > 0).sum()))
        render_px = depth.size
    wall = time.perf_counter() - start
    renderer.close()
    ratio = np.array(shaded, float) / np.maximum(np.array(covered, float), 1.0)
    result = {"frames": len(covered), "render_pixels": render_px, "covered_pixels_mean": float(np.mean(covered)),
              "shaded_per_covered_mean": round(float(ratio.mean()), 4),
              "shaded_per_covered_max": round(float(ratio.max()), 4),
              "ms_per_frame_no_culling": round(wall / len(covered) * 1e3, 2)}
    print(json.dumps(result))


if __name__ == "__main__":
    main()
