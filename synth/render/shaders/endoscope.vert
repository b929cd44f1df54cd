#version 330 core
// Endoscope vertex shader: pyrender's attribute layout, world-space outputs.
layout(location = 0) in vec3 position;
layout(location = NORMAL_LOC) in vec3 normal;
#ifdef TEXCOORD_0_LOC
layout(location = TEXCOORD_0_LOC) in vec2 texcoord_0;
#endif
layout(location = INST_M_LOC) in mat4 inst_m;
// (pyrender's preprocessor knows #ifdef only: the peristalsis blocks nest three of them)
#ifdef PERISTALSIS
#ifdef TANGENT_LOC
#ifdef TEXCOORD_1_LOC
// synth.deform.peristalsis: the wall vertex's outward radial unit vector and arc length (m),
// and the centerline's direction there (octahedral)
layout(location = TANGENT_LOC) in vec4 tangent;
layout(location = TEXCOORD_1_LOC) in vec2 texcoord_1;
uniform int n_waves;
uniform float wave_centre[MAX_WAVES];
uniform float wave_amplitude[MAX_WAVES];
uniform float wave_sigma;

vec3 oct_decode(vec2 e)
{
    vec3 v = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    if (v.z < 0.0) {
        v.xy = (1.0 - abs(v.yx)) * vec2(v.x >= 0.0 ? 1.0 : -1.0, v.y >= 0.0 ? 1.0 : -1.0);
    }
    return normalize(v);
}
#endif
#endif
#endif

uniform mat4 M;
uniform mat4 V;
uniform mat4 P;

#ifdef COLOR_0_LOC
// a bubble's vertex (synth.artefacts.bubbles): the normal of the wall under its bubble
layout(location = COLOR_0_LOC) in vec4 color_0;
out vec3 bubble_wall_normal;
#endif

out vec3 frag_position;
out vec3 frag_normal;
out vec2 uv_0;
#ifdef WET_SPARKLE
out vec3 rest_position;  // world position before the waves move the wall (the film's droplets stay put)
#endif

void main()
{
    mat4 model = M * inst_m;
    vec3 p = position;
    vec3 n = normal;
#ifdef PERISTALSIS
#ifdef TANGENT_LOC
#ifdef TEXCOORD_1_LOC
    // p(t) = p0 - d(s, t) u; the surface of revolution's normal tilts by d'(s) along the centerline
    float d = 0.0;
    float dd = 0.0;
    for (int i = 0; i < n_waves; i++) {
        float x = (tangent.w - wave_centre[i]) / wave_sigma;
        float g = wave_amplitude[i] * exp(-0.5 * x * x);
        d += g;
        dd -= g * x / wave_sigma;
    }
    p -= d * tangent.xyz;
    n = normalize(n + dot(n, tangent.xyz) * dd * oct_decode(texcoord_1));
#endif
#endif
#endif
#ifdef WET_SPARKLE
    rest_position = (model * vec4(position, 1.0)).xyz;
#endif
    vec4 world = model * vec4(p, 1.0);
    gl_Position = P * V * world;
    frag_position = world.xyz;
    mat3 rot = mat3(model);  // rigid model transforms only
    frag_normal = rot * n;
#ifdef COLOR_0_LOC
    bubble_wall_normal = rot * color_0.xyz;
#endif
#ifdef TEXCOORD_0_LOC
    uv_0 = texcoord_0;
#else
    uv_0 = vec2(0.0);
#endif
}
