"""Ex-vivo bench scene (EndoSLAM): an opened porcine organ sewn onto a white foam block.

The EndoSLAM bench recordings show cleaned porcine organs cut open and sewn onto white
high-density foam blocks (30 x 30 x 17 cm) with an L- or Z-shaped semi-cylindrical channel
(colon, small intestine) or an O-shaped semi-spherical bowl (stomach), filmed in a dark
room by a robot-held camera moving along the channel. This module builds that geometry
(no GL): the tissue lining the channel (an `OrganMesh` whose centerline is the camera
path), the visible foam surfaces, and the free radius that keeps the camera off them.

World frame: metres, +z up (gravity -z). The block's bottom face is z = 0, its top face
z = block height ("top"), centred on x = y = 0.

Channel (L, Z): the channel axis is a planar path of straight runs and 90-degree circular
bends in the top plane. Its cross-section is a half circle of radius R below the top plane,
joined to the top face by a rim fillet; the tissue lines it with a thickness, laps over the
rim onto the foam top by `overlap_m`, and carries transverse folds, longitudinal wrinkles
and low-frequency bumps as a displacement along the wall normal (toward the camera path).
The tissue just ends at its first and last ring (an open cut edge); beyond each end the bare
foam channel goes on for `channel_extension_m` and is closed by a vertical foam end wall.
The camera path runs under the axis at a depth of `path_depth` x R below the top plane;
tissue ring i is the channel's cross-section at path sample i (columns across the channel
from one lap edge to the other).

Bowl (O): a hemisphere of radius R carved into the block top, lined the same way (rugae for
the stomach). The camera path is an open arc of `bowl_arc_deg` of a horizontal circle inside
the bowl; tissue ring i is the meridian (pole to lap edge) at the azimuth of path sample i.
The tissue still covers the whole bowl: the meridians of the arc's gap are appended after
the path's rings and belong to the nearer end ring.

The foam is a heightfield grid over the block top (z = top outside the channel; under the
tissue's lap it drops by `foam_drop_m` and the faces entirely under the tissue are left
out, so it never shows through the tissue), the bare channel ends (swept profile) with
their end walls, and the block's four side faces. The tissue is an open surface: the
renderer's portal occlusion culling (made for closed tubes) does not apply to it.

The package: `params` (ScaffoldParams, Scaffold), `profile` (the cross-section), `relief`,
`layout` (the L/Z channel path), `surfaces` (mesh and foam helpers), `build`.
"""

from synth.organs.scaffold.build import build_scaffold, resolve_shape
from synth.organs.scaffold.params import (
    ORGAN_KINDS,
    SHAPES,
    TRAJECTORY_OVERRIDES,
    Scaffold,
    ScaffoldParams,
)

__all__ = ["ORGAN_KINDS", "SHAPES", "TRAJECTORY_OVERRIDES", "Scaffold", "ScaffoldParams", "build_scaffold",
           "resolve_shape"]
