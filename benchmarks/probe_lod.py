"""The light control's probe on a decimated mesh: its cost and its error against the full mesh.

For each probe cell size (0 = the full mesh), renders the probe of every frame of the default
scene, times it, runs the controller, and compares the brightness estimates and the gains with
those of the full mesh. The last line of output is JSON.

    python benchmarks/probe_lod.py --frames 120 --cells 0,0.002,0.003,0.005 --domain in-vivo
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--cells", default="0,0.002,0.003,0.005", help="comma-separated cell sizes (m)")
    parser.add_argument("--domain", default="in-vivo")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    import numpy as np

    from synth.config import load_config
    from synth.light_pass import controlled_scene, probe_frame, probe_plan
    from synth.profiling import StageTimer
    from synth.render.frames import make_renderer
    from synth.render.parallel import llvmpipe_threads
    from synth.scene import build_scene

    out = {"frames": args.frames, "domain": args.domain, "seed": args.seed, "cells": {}}
    reference = None
    for cell in [float(c) for c in args.cells.split(",")]:
        cfg = load_config(None, [{"frames": args.frames, "out": "/tmp/unused", "domain": args.domain,
                                  "seed": args.seed, "light_control": {"probe_cell_m": cell}}])
        scene = build_scene(cfg)
        start = time.perf_counter()
        with llvmpipe_threads(1):
            renderer = make_renderer(scene, StageTimer(), True)
        setup = time.perf_counter() - start
        coarse = probe_plan(scene)
        probe_frame(scene, renderer, coarse, 0)  # warm-up
        start = time.perf_counter()
        probes = [probe_frame(scene, renderer, coarse, i) for i in range(args.frames)]
        ms = (time.perf_counter() - start) / args.frames * 1e3
        renderer.close()
        lit = controlled_scene(scene, probes)
        unit = controlled_scene(dataclasses.replace(
            scene, config=dataclasses.replace(cfg, light_control=dataclasses.replace(cfg.light_control,
                                                                                    enabled=False))), probes)
        row = {"probe_ms": round(ms, 2), "setup_s": round(setup, 2)}
        if reference is None:
            reference = (unit.light_luminance, lit.light_gains)
        else:
            rel = unit.light_luminance / reference[0] - 1.0
            gain = lit.light_gains / reference[1] - 1.0
            row.update({
                "unit_gain_luminance_rel_error": {"median": round(float(np.median(rel)), 4),
                                                  "p95_abs": round(float(np.quantile(np.abs(rel), 0.95)), 4),
                                                  "max_abs": round(float(np.abs(rel).max()), 4)},
                "gain_rel_error": {"median": round(float(np.median(gain)), 4),
                                   "p95_abs": round(float(np.quantile(np.abs(gain), 0.95)), 4),
                                   "max_abs": round(float(np.abs(gain).max()), 4)},
            })
        out["cells"][str(cell)] = row
        print(json.dumps({str(cell): row}), flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
