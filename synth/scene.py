"""The scene model of a sequence: organ, polyps, texture, camera, trajectory and render plan,
generated deterministically from the seed (backend-free: nothing here touches GL).

Each part draws from its own stream of the seed (`seed_streams`), so changing one part's
settings does not move the others.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synth.artefacts.bubbles import BUBBLE_STREAM, Bubble, clear_of_path, sample_bubbles
from synth.artefacts.fluid import FLUID_STREAM, Pool, sample_pools
from synth.artefacts.mucus import MUCUS_STREAM, Strand, sample_strands, strands_clear_of_path
from synth.artefacts.residue import RESIDUE_STREAM, Flake, flakes_clear_of_path, sample_residue
from synth.config import ConfigError, RenderConfig
from synth.deform.peristalsis import MAX_WAVES, Waves, check_peristalsis, most_at_once, sample_waves
from synth.geometry.render_plan import RenderPlan, plan_render
from synth.motion.frame_rate import adaptive_times
from synth.organs.geometry import OrganGeometry
from synth.organs.polyps import Polyp, SurfaceMesh, clear_radius_with_polyps, merge_surfaces, sample_polyps
from synth.organs.registry import build_organ, organ_spec
from synth.organs.scaffold import build_scaffold
from synth.randomize import (
    randomize_camera,
    randomize_effects,
    randomize_lighting,
    randomize_texture,
    sample_randomization,
)
from synth.resources import Rig, load_camera, load_rig
from synth.texture.foam import make_foam_material
from synth.texture.mucosa import MucosaTexture, make_mucosa
from synth.trajectory import Trajectory, min_wall_distance, motion_statistics, sample_trajectory, simulate_motion

MESH_FORMATS = (".ply", ".obj")


@dataclass(frozen=True)
class Scene:
    """Everything a sequence is rendered from, generated deterministically from the seed."""

    config: RenderConfig
    camera: object  # CameraModel, KannalaBrandtCamera or ScaramuzzaCamera
    organ: OrganGeometry
    polyps: tuple[Polyp, ...]
    texture: MucosaTexture
    trajectory: Trajectory
    plan: RenderPlan
    # capsule-to-camera transform (4, 4): identity unless the camera sits on a two-camera rig
    offset: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(4))
    rig: Rig | None = None
    back: Scene | None = None  # the rig's second (backward-looking) stream
    randomization: dict = dataclasses.field(default_factory=dict)  # the sampled values ({}: off)
    # surfaces with their own material around the organ (ex-vivo: the foam scaffold)
    backdrops: tuple[tuple[SurfaceMesh, MucosaTexture], ...] = ()
    # per frame, the light control's gain and measured luminance ((N,) each; None until
    # `with_light_control` has run: every frame at gain 1)
    light_gains: np.ndarray | None = None
    light_luminance: np.ndarray | None = None
    # the wall's peristaltic waves (None: a rigid wall)
    waves: Waves | None = None
    # bubbles on and above the wall (synth.artefacts.bubbles; () when off)
    bubbles: tuple[Bubble, ...] = ()
    # pools of turbid fluid in the lumen (synth.artefacts.fluid; () when off)
    pools: tuple[Pool, ...] = ()
    # residue flakes on the wall (synth.artefacts.residue; () when off)
    flakes: tuple[Flake, ...] = ()
    # mucus strands between points of the wall (synth.artefacts.mucus; () when off)
    strands: tuple[Strand, ...] = ()

    @property
    def effects(self):
        """The lens and sensor effects after domain randomization."""
        return randomize_effects(self.config.effects, self.randomization)

    @property
    def lighting(self):
        """The lighting after domain randomization."""
        return randomize_lighting(self.config.lighting, self.randomization)

    @property
    def clear_radius(self) -> np.ndarray:
        """Free radius around the centerline (N,), reduced next to polyps."""
        if not self.polyps:
            return self.organ.clear_radius
        line = self.organ.mesh.centerline
        return clear_radius_with_polyps(line.s, self.organ.clear_radius, self.organ.radius.min(axis=1),
                                        list(self.polyps))

    @property
    def surface_vertices(self) -> np.ndarray:
        """Every rendered vertex (organ, polyps, backdrops), for wall-distance checks."""
        return np.concatenate([self.organ.mesh.vertices, *(p.mesh.vertices for p in self.polyps),
                               *(b.vertices for b, _ in self.backdrops)])


def seed_streams(seed: int) -> list[np.random.SeedSequence]:
    """Independent seed streams for the organ, the texture, the trajectory, the polyps, the
    domain randomization, the backdrop texture and the peristaltic waves (a SeedSequence's
    children depend only on their index: the first ones are those of earlier format versions,
    so sequences reproduce)."""
    return np.random.SeedSequence(seed).spawn(7)


def _build_organ(cfg: RenderConfig, rng: np.random.Generator, backdrop_rng: np.random.Generator
                 ) -> tuple[OrganGeometry, tuple[tuple[SurfaceMesh, MucosaTexture], ...]]:
    """The organ surface (in-vivo: the closed lumen; ex-vivo: the opened organ lining a foam
    scaffold's channel, whose centerline is the camera path) and its backdrop surfaces."""
    if cfg.domain == "ex-vivo":
        try:
            bench = build_scaffold(cfg.organ, cfg.ex_vivo, rng)
        except ValueError as exc:
            raise ConfigError(str(exc) if str(exc).startswith("ex_vivo") else f"ex_vivo: {exc}") from None
        return bench.organ_geometry(), ((bench.foam, make_foam_material(backdrop_rng)),)
    return build_organ(cfg.organ, cfg, rng), ()


def build_scene(cfg: RenderConfig) -> Scene:
    """Organ, texture, trajectory and polyps each draw from their own stream of the seed."""
    organ_seq, texture_seq, traj_seq, polyp_seq, random_seq, backdrop_seq, wave_seq = seed_streams(cfg.seed)
    randomization = sample_randomization(cfg.randomize, np.random.default_rng(random_seq))
    camera = randomize_camera(load_camera(cfg.camera), randomization)
    organ, backdrops = _build_organ(cfg, np.random.default_rng(organ_seq), np.random.default_rng(backdrop_seq))
    polyps = tuple(sample_polyps(organ.mesh, organ.radius, cfg.polyps, np.random.default_rng(polyp_seq)))
    family = randomization.get("texture_family") or cfg.texture_family or organ_spec(cfg.organ).texture_family
    texture = make_mucosa(randomize_texture(cfg.texture, randomization), np.random.default_rng(texture_seq),
                          family=family)
    plan = plan_render(camera, oversample=cfg.render.oversample, density_quantile=cfg.render.density_quantile)
    rig = load_rig(cfg.camera)
    offset = rig.front_offset if rig else np.eye(4)
    scene = Scene(cfg, camera, organ, polyps, texture, None, plan, offset, rig,  # type: ignore[arg-type]
                  randomization=randomization, backdrops=backdrops)
    capsule = _sample_capsule_trajectory(scene, cfg.frames, camera.fps)
    waves = _sample_waves(cfg, organ, float(capsule.times[-1]), np.random.default_rng(wave_seq))
    bubbles = clear_of_path(sample_bubbles(organ.mesh, cfg.artefacts.bubbles,
                                           np.random.default_rng([cfg.seed, BUBBLE_STREAM])),
                            capsule.poses[:, :3, 3], cfg.artefacts.bubbles.clearance_m)
    pools = sample_pools(organ.mesh.centerline, organ.radius.mean(axis=1), cfg.artefacts.fluid,
                         np.random.default_rng([cfg.seed, FLUID_STREAM]))
    flakes = flakes_clear_of_path(sample_residue(organ.mesh, cfg.artefacts.residue,
                                                 np.random.default_rng([cfg.seed, RESIDUE_STREAM])),
                                  capsule.poses[:, :3, 3], cfg.artefacts.residue.clearance_m)
    strands = strands_clear_of_path(sample_strands(organ.mesh, cfg.artefacts.mucus,
                                                   np.random.default_rng([cfg.seed, MUCUS_STREAM])),
                                    capsule.poses[:, :3, 3], cfg.artefacts.mucus.clearance_m)
    scene = dataclasses.replace(scene, trajectory=Trajectory(capsule.times, capsule.poses @ offset), waves=waves,
                                bubbles=tuple(bubbles), pools=tuple(pools), flakes=tuple(flakes),
                                strands=tuple(strands))
    if rig is None:
        return scene
    back_camera = randomize_camera(load_camera(rig.back_camera), randomization)
    back_plan = plan_render(back_camera, oversample=cfg.render.oversample,
                            density_quantile=cfg.render.density_quantile)
    back = dataclasses.replace(scene, camera=back_camera, plan=back_plan, offset=rig.back_offset,
                               trajectory=Trajectory(capsule.times, capsule.poses @ rig.back_offset))
    return dataclasses.replace(scene, back=back)


def _sample_waves(cfg: RenderConfig, organ: OrganGeometry, duration_s: float, rng: np.random.Generator
                  ) -> Waves | None:
    """The sequence's peristaltic waves, or None (peristalsis off). Raises ConfigError for
    settings the organ cannot honour."""
    p = cfg.peristalsis
    if not p.enabled:
        return None
    if cfg.domain != "in-vivo":
        raise ConfigError("'peristalsis.enabled' needs a closed lumen: tissue on the ex-vivo scaffold does not "
                          "contract; use peristalsis.enabled=false with domain ex-vivo")
    length = organ.mesh.centerline.length
    check_peristalsis(p, length)
    clearance = cfg.trajectory.clearance_m
    if p.amplitude_mm * 1e-3 * (1 + p.amplitude_spread) >= clearance:
        raise ConfigError(f"'peristalsis.amplitude_mm' {p.amplitude_mm:g} mm (x {1 + p.amplitude_spread:g} at most) "
                          f"would bring the wall past the camera's clearance ({clearance * 1e3:g} mm): use below "
                          f"{clearance * 1e3 / (1 + p.amplitude_spread):.3g} or raise trajectory.clearance_m")
    waves = sample_waves(p, length, duration_s, rng)
    # the shader holds MAX_WAVES waves: about rate x (organ length / speed) are under way at once
    busiest = most_at_once(waves, np.linspace(0.0, duration_s, 64), length)
    if busiest > MAX_WAVES:
        most = MAX_WAVES * p.speed_mm_s * 1e-3 / (length + p.wavelength_mm * 2e-3)
        raise ConfigError(f"'peristalsis.rate_hz' {p.rate_hz:g} puts {busiest} waves on this {length:.2f} m organ at "
                          f"once, more than {MAX_WAVES}; use at most {most:.3g} or a faster speed_mm_s")
    return waves


def _capsule_params(scene: Scene):
    """The trajectory parameters; on a rig the capsule centre keeps the clearance plus half
    the rig's baseline from the wall."""
    params = scene.config.trajectory
    if scene.rig is not None:
        params = dataclasses.replace(params, clearance_m=params.clearance_m + 0.5 * scene.rig.baseline_m)
    return params


def _sample_capsule_trajectory(scene: Scene, n: int, rate_hz: float) -> Trajectory:
    """The capsule's motion from the seed's trajectory stream, captured at `rate_hz` or, with
    frame_rate.mode adaptive, at the times the adaptive rate gives (synth.motion.frame_rate)."""
    cfg = scene.config
    params = _capsule_params(scene)
    rng = np.random.default_rng(seed_streams(cfg.seed)[2])
    if cfg.frame_rate.mode != "adaptive":
        return sample_trajectory(scene.organ.mesh.centerline, scene.clear_radius, n, rate_hz, params, rng)
    fr = cfg.frame_rate
    motion = simulate_motion(scene.organ.mesh.centerline, scene.clear_radius, (n - 1) / fr.min_fps, params, rng)
    return motion.at(adaptive_times(motion, n, fr))


def trajectory_at_rate(scene: Scene, rate_hz: float) -> Trajectory | None:
    """The sequence's motion (same seed stream, same continuous processes: each model's
    simulation is causal) sampled at `rate_hz` over the sequence's duration, e.g. 20 Hz to
    compare with the EndoSLAM motion tables."""
    n = int(scene.trajectory.times[-1] * rate_hz) + 1
    if n < 3:
        return None
    params = _capsule_params(scene)
    capsule = sample_trajectory(scene.organ.mesh.centerline, scene.clear_radius, n, rate_hz, params,
                                np.random.default_rng(seed_streams(scene.config.seed)[2]))
    return Trajectory(capsule.times, capsule.poses @ scene.offset)


def motion(scene: Scene) -> dict[str, dict]:
    """meta.json's motion statistics: at the frame rate and at 20 Hz (the EndoSLAM tables' rate)."""
    traj = scene.trajectory
    fine = trajectory_at_rate(scene, 20.0)
    return {"at_frame_rate": motion_statistics(traj.times, traj.poses[:, :3, 3]),
            "at_20hz": motion_statistics(fine.times, fine.poses[:, :3, 3]) if fine else {}}


def min_wall_distance_m(scene: Scene) -> float:
    """The closest the camera comes to any rendered surface over the sequence (metres)."""
    return float(min_wall_distance(scene.surface_vertices, scene.trajectory.poses[:, :3, 3]).min())


def check_scene(scene: Scene) -> tuple[float, ...]:
    """Settings that the scene's camera cannot honour. Raises ConfigError. Returns each camera
    stream's closest approach to the wall (metres; front, then a rig's back stream)."""
    cfg = scene.config
    for s in (scene, scene.back):
        if s is not None and cfg.effects.defocus.enabled and s.camera.depth_of_field_m is None:
            raise ConfigError(f"effects.defocus needs the camera's depth of field; preset {s.camera.name!r} "
                              "has none (depth_of_field_m: null): disable effects.defocus")
    return check_clearance(scene)


def check_clearance(scene: Scene) -> tuple[float, ...]:
    """The wall-distance check of the render (the camera keeps at least half of
    trajectory.clearance_m from every surface), made before anything is written: a clearance
    larger than the organ's free radius leaves the camera on the centerline, too near the wall.
    Returns each stream's closest approach (metres)."""
    traj = scene.config.trajectory
    clearance = traj.clearance_m
    if traj.model != "spline":
        # the event-driven models can come to rest anywhere between the end margins: the
        # narrowest free radius there bounds the clearance, whatever this seed's frames visit
        line = scene.organ.mesh.centerline
        span = (line.s >= traj.end_margin_m) & (line.s <= line.length - traj.end_margin_m)
        narrowest = float(np.min(scene.clear_radius[span])) if span.any() else float(np.min(scene.clear_radius))
        if clearance >= narrowest:
            hint = np.floor(1e4 * narrowest) / 1e4
            raise ConfigError(f"'trajectory.clearance_m' {clearance:g} m is larger than the organ allows: its free "
                              f"radius is {narrowest:.4f} m at the narrowest; use a value below {hint:g}")
    walls = []
    for s in (scene, scene.back):
        if s is None:
            continue
        wall = min_wall_distance_m(s)
        walls.append(wall)
        if wall < 0.5 * clearance:
            hint = np.floor(2e4 * wall) / 1e4  # a clearance under twice the distance passes this check
            raise ConfigError(f"'trajectory.clearance_m' {clearance:g} m is larger than the organ allows: the camera "
                              f"comes {wall:.4f} m from the wall, less than half of it; use a value below {hint:g}")
    return tuple(walls)


def organ_trimesh(scene: Scene):
    """The organ surface with its polyps and backdrops as one trimesh.Trimesh (world metres)."""
    import trimesh

    mesh = scene.organ.mesh.to_trimesh()
    extra = [p.mesh for p in scene.polyps] + [b for b, _ in scene.backdrops]
    if extra:
        more = merge_surfaces(extra)
        mesh = trimesh.util.concatenate([mesh, trimesh.Trimesh(more.vertices, more.faces, process=False)])
    return mesh


def export_organ_mesh(scene: Scene, path: str | Path) -> None:
    """Write the organ surface (and its polyps) as PLY or OBJ (format from the suffix)."""
    organ_trimesh(scene).export(str(path))
