import numpy as np
import pytest
import trimesh

from synth.organs.colon import ColonParams, build_colon
from synth.trajectory import TrajectoryParams, motion_statistics, sample_trajectory


@pytest.fixture(scope="module")
def colon():
    return build_colon(ColonParams(), np.random.default_rng(0))


def sample(colon, n, fps, seed=0, **kw):
    return sample_trajectory(colon.mesh.centerline, colon.clear_radius, n, fps,
                             TrajectoryParams(**kw), np.random.default_rng(seed))


def test_motion_matches_endoslam_tables_at_20hz(colon):
    traj = sample(colon, 20 * 600, 20.0)
    st = motion_statistics(traj.times, traj.poses[:, :3, 3])
    assert 16.8 <= st["speed_mean_mm_s"] <= 26.0
    assert 12.7 <= st["speed_std_mm_s"] <= 22.5
    assert 13.0 <= st["speed_median_mm_s"] <= 21.0
    assert 22.0 <= st["speed_q3_mm_s"] <= 36.0
    assert 100.0 <= st["speed_max_mm_s"] <= 290.0
    assert 280.0 <= st["acceleration_mean_mm_s2"] <= 520.0


def test_frames_at_camera_rate_and_valid_rotations(colon):
    traj = sample(colon, 50, 3.0)
    np.testing.assert_allclose(traj.times, np.arange(50) / 3.0)
    rot = traj.poses[:, :3, :3]
    np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(rot), 1, atol=1e-9)


def test_long_request_stays_inside_and_off_the_wall(colon):
    p = TrajectoryParams()
    traj = sample(colon, 2000, 3.0, seed=4)  # ~11 min at 3 fps: several passes of the organ
    pos = traj.poses[:, :3, 3]
    line = colon.mesh.centerline
    # Exact distance to the surface (not just to vertices) on a subset.
    tm = colon.mesh.to_trimesh()
    _, dist, _ = trimesh.proximity.closest_point(tm, pos[::10])
    assert dist.min() >= p.clearance_m * 0.75
    # The camera stays inside the lumen: nearest centerline point is within the wall radius.
    from scipy.spatial import cKDTree
    d_axis, idx = cKDTree(line.points).query(pos)
    assert (d_axis < colon.radius[idx].min(axis=1)).all()
    assert line.s[idx].min() > p.end_margin_m * 0.5 and line.s[idx].max() < line.length - p.end_margin_m * 0.5


def test_views_mostly_along_the_lumen(colon):
    traj = sample(colon, 600, 3.0, seed=1)
    from scipy.spatial import cKDTree
    line = colon.mesh.centerline
    _, idx = cKDTree(line.points).query(traj.poses[:, :3, 3])
    cos = np.abs(np.sum(traj.poses[:, :3, 2] * line.tangent[idx], axis=1))
    assert np.median(cos) > 0.85


def test_seeded(colon):
    a, b, c = sample(colon, 30, 3.0, 7), sample(colon, 30, 3.0, 7), sample(colon, 30, 3.0, 8)
    np.testing.assert_array_equal(a.poses, b.poses)
    assert not np.allclose(a.poses, c.poses)


@pytest.mark.parametrize("tilt", [25.0, 45.0])
def test_view_tilt_turns_the_view_toward_the_normal_both_ways(colon, tilt):
    """With view_tilt_deg the mean angle between the view and the path normal is 90 - tilt,
    forward and after a reversal (the turn goes through the normal's side); 0 = unchanged."""
    from scipy.spatial import cKDTree
    line = colon.mesh.centerline
    kw = dict(yaw_pitch_std_deg=0.0, lateral_fraction=0.0, jitter_mm=0.0, end_margin_m=0.6, turn_time_s=0.5)
    base = sample(colon, 900, 3.0, seed=2, **kw)
    tilted = sample(colon, 900, 3.0, seed=2, view_tilt_deg=tilt, **kw)
    np.testing.assert_allclose(tilted.poses[:, :3, 3], base.poses[:, :3, 3])
    _, idx = cKDTree(line.points).query(tilted.poses[:, :3, 3])
    view, normal, tangent = tilted.poses[:, :3, 2], line.normal[idx], line.tangent[idx]
    along = np.sum(view * tangent, axis=1)
    assert (along > 0.5).sum() > 100 and (along < -0.5).sum() > 100  # both headings occur
    toward_normal = np.degrees(np.arcsin(np.clip(np.sum(view * normal, axis=1), -1, 1)))
    on_tilt = np.abs(toward_normal - tilt) < 2.0
    assert on_tilt[along > 0.5].mean() > 0.97 and on_tilt[along < -0.5].mean() > 0.97  # all but the turns
    assert toward_normal.min() > -2.0  # the reversal turn never looks away from the normal side
