#version 330 core
// Endoscope fragment shader: LEDs next to the lens as spot lights with a cos^mu lobe and
// inverse-square falloff, Lambert diffuse plus a GGX specular lobe of a wet mucus layer
// (Fresnel reflectance of water), optional ambient, exposure and a soft-shoulder tone curve to sRGB.
// Compile-time constants come from synth.render.renderer (pyrender substitutes define
// names textually, so they are not spelled out in comments).
struct SpotLight {
    vec3 color;
    float intensity;
    float range;
    vec3 position;
    vec3 direction;
    float light_angle_scale;
    float light_angle_offset;
};

struct Material {
    vec3 emissive_factor;
    vec4 base_color_factor;
    float metallic_factor;
    float roughness_factor;
#ifdef HAS_BASE_COLOR_TEX
    sampler2D base_color_texture;
#endif
};

uniform SpotLight spot_lights[MAX_SPOT_LIGHTS];
uniform int n_spot_lights;
uniform vec3 ambient_light;
uniform vec3 cam_pos;
uniform Material material;

// Lobe of one LED, cos(theta)^mu, specialised at compile time.
float LED_LOBE(float c) { return LED_LOBE_EXPR; }

in vec3 frag_position;
in vec3 frag_normal;
in vec2 uv_0;

#ifdef WET_SPARKLE
// Wet sparkle (synth.texture.sparkle, whose droplet_field is this block's NumPy twin): droplets
// of a mucus film on a jittered lattice of cubic cells in the rest frame, one cell per fragment.
in vec3 rest_position;

uvec3 pcg3d(uvec3 v)
{
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.z; v.y += v.z * v.x; v.z += v.x * v.y;
    v ^= v >> 16u;
    v.x += v.y * v.z; v.y += v.z * v.x; v.z += v.x * v.y;
    return v;
}
#endif

#ifdef COLOR_0_LOC
in vec3 bubble_wall_normal;
#endif

out vec4 frag_color;

const float PI = 3.141592653589793;

#ifdef TURBID_MEDIUM
// Turbid fluid (synth.artefacts.fluid, whose path_in_fluid is this block's NumPy twin): pools
// below a level surface, each cut to a slab along the centerline; light through them is
// attenuated and the LEDs' light scattered back.
uniform int medium_off;  // 1 while the light control's probes render (they meter without fluid)
const vec4 pool_centre_level[POOL_COUNT] = POOL_CENTRE_LEVEL;  // centre (m), level above it (m)
const vec4 pool_axis_half[POOL_COUNT] = POOL_AXIS_HALF;  // unit axis, half length (m)
const vec4 pool_across_one[POOL_COUNT] = POOL_ACROSS_ONE;  // unit vectors across the axis, half width (m)
const vec4 pool_across_two[POOL_COUNT] = POOL_ACROSS_TWO;


void clip_below(float f0, float df, inout float t0, inout float t1)
{
    // narrow [t0, t1] to where f0 + t df <= 0
    if (df > 0.0) t1 = min(t1, -f0 / df);
    else if (df < 0.0) t0 = max(t0, -f0 / df);
    else if (f0 > 0.0) t1 = -1.0;
}

// narrow [t0, t1] to where |(a + t d - c) . axis| <= half (rel = a - c)
void clip_slab(vec4 axis_half, vec3 rel, vec3 d, inout float t0, inout float t1)
{
    float along = dot(rel, axis_half.xyz);
    float d_along = dot(d, axis_half.xyz);
    clip_below(along - axis_half.w, d_along, t0, t1);
    clip_below(-along - axis_half.w, -d_along, t0, t1);
}

// the camera-to-surface ray through the pools: returns the colour seen, and the path (m) in fluid
vec3 through_medium(vec3 color, vec3 a, vec3 b, out float path)
{
    path = 0.0;
    if (medium_off == 1) return color;
    vec3 d = b - a;
    float len = length(d);
    float best = 0.0;
    vec3 mid = a;
    for (int k = 0; k < POOL_COUNT; k++) {
        vec3 c = pool_centre_level[k].xyz;
        float t0 = 0.0;
        float t1 = 1.0;
        clip_below(dot(a - c, POOL_UP_DIR) - pool_centre_level[k].w, dot(d, POOL_UP_DIR), t0, t1);
        clip_slab(pool_axis_half[k], a - c, d, t0, t1);
        clip_slab(pool_across_one[k], a - c, d, t0, t1);
        clip_slab(pool_across_two[k], a - c, d, t0, t1);
        float seg = max(t1 - t0, 0.0) * len;
        path += seg;
        if (seg > best) {
            best = seg;
            mid = a + d * (0.5 * (t0 + t1));
        }
    }
    if (path <= 0.0) return color;
    float irr = 0.0;
    for (int i = 0; i < N_LEDS; i++) {
        vec3 to_light = spot_lights[i].position - mid;
        float inv_d = inversesqrt(max(dot(to_light, to_light), 1e-10));
        float cos_t = max(-dot(to_light * inv_d, spot_lights[0].direction), 0.0);
        float cone = clamp(cos_t * spot_lights[0].light_angle_scale + spot_lights[0].light_angle_offset, 0.0, 1.0);
        irr += LED_LOBE(cos_t) * cone * (inv_d * inv_d);
    }
    vec3 radiance = spot_lights[0].color * spot_lights[0].intensity * (LED_REF_DIST * LED_REF_DIST);
    vec3 T = exp(-POOL_EXTINCTION * path);
    return color * T + POOL_ALBEDO * (vec3(1.0) - T) * radiance * irr;
}
#endif

// alpha: the surface label from the material's emissive r (synth.render.gl_passes decodes it),
// plus 16/255 where the view crosses fluid
float label_alpha(float path)
{
#ifdef TURBID_MEDIUM
    if (path >= POOL_MIN_PATH) return material.emissive_factor.r + 16.0 / 255.0;
#endif
    return material.emissive_factor.r;
}

vec3 srgb_to_linear(vec3 c) { return pow(c, vec3(2.2)); }
vec3 linear_to_srgb(vec3 c) { return pow(c, vec3(1.0 / 2.2)); }

void main()
{
    vec3 albedo = material.base_color_factor.rgb;
    vec3 v = normalize(cam_pos - frag_position);
    vec3 n = normalize(frag_normal);
    if (dot(n, v) < 0.0) n = -n;
#ifdef HAS_BASE_COLOR_TEX
    vec4 tex = texture(material.base_color_texture, uv_0);
    albedo *= srgb_to_linear(tex.rgb);
    // Bump mapping of the relief in alpha (metres) from screen-space derivatives
    // (Mikkelsen 2010): no tangents and no second texture fetch needed.
    float relief = tex.a * HEIGHT_SCALE;
    vec3 dpdx = dFdx(frag_position);
    vec3 dpdy = dFdy(frag_position);
    vec3 r1 = cross(dpdy, n);
    vec3 r2 = cross(n, dpdx);
    float det = dot(dpdx, r1);
    vec3 grad = sign(det) * (dFdx(relief) * r1 + dFdy(relief) * r2);
    n = normalize(abs(det) * n - grad);
#endif
#ifdef BUBBLES
    // A bubble (synth.artefacts.bubbles): a clear water film. The wall behind it shows through
    // (its texture is in albedo, lit with the normal of the wall under the bubble) times the
    // film's transmission (1 - F); the film reflects the LEDs (sharp GGX lobes: the bright spots).
    if (material.emissive_factor.g > 0.5) {
        vec3 nb = normalize(frag_normal);
        if (dot(nb, v) < 0.0) nb = -nb;
        vec3 nw = v;  // the wall under the bubble
#ifdef COLOR_0_LOC
        nw = normalize(bubble_wall_normal);
        if (dot(nw, v) < 0.0) nw = -nw;
#endif
        float c = max(dot(nb, v), 1e-4);
        float xb = 1.0 - c;
        float Fb = F0 + (1.0 - F0) * xb * xb * xb * xb * xb;
        float wall_light = 0.0;
        float film_spec = 0.0;
        for (int i = 0; i < N_LEDS; i++) {
            vec3 to_light = spot_lights[i].position - frag_position;
            float inv_d = inversesqrt(max(dot(to_light, to_light), 1e-10));
            vec3 l = to_light * inv_d;
            float cos_t = max(-dot(l, spot_lights[0].direction), 0.0);
            float cone = clamp(cos_t * spot_lights[0].light_angle_scale + spot_lights[0].light_angle_offset, 0.0, 1.0);
            float irr = LED_LOBE(cos_t) * cone * (inv_d * inv_d);
#ifdef WRAP
            wall_light += irr * max((dot(nw, l) + WRAP) / (1.0 + WRAP), 0.0);  // as the wall's own diffuse
#else
            wall_light += irr * max(dot(nw, l), 0.0);
#endif
            vec3 h = normalize(l + v);
            float ndh = max(dot(nb, h), 0.0);
            float vdh = max(dot(v, h), 1e-2);
            float t = ndh * ndh * (BUBBLE_ALPHA2 - 1.0) + 1.0;
            float xh = 1.0 - vdh;
            float Fh = F0 + (1.0 - F0) * xh * xh * xh * xh * xh;
            float tv = t * vdh;
            film_spec += irr * max(dot(nb, l), 0.0) * Fh / (tv * tv);
        }
        film_spec *= BUBBLE_ALPHA2 * 0.25 / PI;
        vec3 radiance_b = spot_lights[0].color * spot_lights[0].intensity * (LED_REF_DIST * LED_REF_DIST);
        vec3 wall = ambient_light * albedo + radiance_b * albedo * wall_light;
        // toward the rim the view through the film bends away (a darker band), and at the very edge
        // the film reflects the lit wall around it (a bright outline)
        float dark = 1.0 - 0.35 * (1.0 - smoothstep(0.2, 0.6, c));
        float edge = 1.0 - smoothstep(0.05, 0.3, c);
        vec3 color_b = wall * ((1.0 - Fb) * dark + BUBBLE_RIM * edge) + radiance_b * PI * film_spec;
        float path_b = 0.0;
#ifdef TURBID_MEDIUM
        color_b = through_medium(color_b, cam_pos, frag_position, path_b);
#endif
        color_b = max(EXPOSURE * color_b - vec3(BLACK_LEVEL), 0.0) / (1.0 - BLACK_LEVEL);
        color_b = vec3(1.0) - exp(-color_b);
        frag_color = vec4(linear_to_srgb(clamp(color_b, 0.0, 1.0)), label_alpha(path_b));
        return;
    }
#endif
    float alpha = max(material.roughness_factor * material.roughness_factor, 1e-3);
    float a2 = alpha * alpha;
#ifdef WET_SPARKLE
    // The film is clear: its caps' normal (ns) shapes the specular lobe only; the diffuse light
    // comes from the tissue under it (n).
    vec3 ns = n;
    float spec_gain = 1.0;
    // the pixel's footprint on the wall (m), outside any branch (derivatives)
    float footprint = max(length(dFdx(frag_position)), length(dFdy(frag_position)));
    if (material.metallic_factor > 0.5) {  // tissue carries the film; the foam does not
        vec3 ng = normalize(frag_normal);
        if (dot(ng, v) < 0.0) ng = -ng;
        ivec3 cell = ivec3(floor(rest_position / DROPLET_CELL));
        uvec3 key = uvec3(cell) ^ uvec3(DROPLET_SEED);
        vec3 h1 = vec3(pcg3d(key) >> 8u) / 16777216.0;
        // clusters: the fill of a block of 4 x 4 x 4 cells is scaled by 2u, u uniform per block
        uvec3 block = uvec3(ivec3(floor(rest_position / (4.0 * DROPLET_CELL)))) ^ uvec3(DROPLET_SEED ^ 0x85EBCA6Bu);
        float cluster = 2.0 * float(pcg3d(block).x >> 8u) / 16777216.0;
        if (h1.x < DROPLET_FILL * cluster) {
            vec3 h2 = vec3(pcg3d(key ^ uvec3(0x9E3779B9u)) >> 8u) / 16777216.0;
            float a = DROPLET_RADIUS * (0.5 + 0.5 * h1.y);
            vec3 rel = rest_position - (vec3(cell) * DROPLET_CELL + a + h2 * (DROPLET_CELL - 2.0 * a));
            float hh = dot(rel, ng);
            float rho2 = a * a - hh * hh;
            vec3 dt = rel - hh * ng;
            float q2 = dot(dt, dt);
            if (rho2 > 0.0 && q2 < rho2) {
                // contact angle U[0.5, 1] x the set one, per droplet
                float R = sqrt(rho2) / (DROPLET_SIN_CONTACT * (0.5 + 0.5 * h1.z));
                ns = normalize(dt / R + ng * sqrt(max(1.0 - q2 / (R * R), 0.0)));
                float spread = footprint / R;  // the cap's normal turns this much over the pixel
                a2 = DROPLET_ALPHA2 + spread * spread;
                spec_gain = DROPLET_GAIN;
            }
        }
    }
#endif
    float ndv = max(dot(n, v), 1e-4);
    // All LEDs share colour, intensity, axis and cone: only their positions differ.
    vec3 led_axis = spot_lights[0].direction;
    float las = spot_lights[0].light_angle_scale;
    float lao = spot_lights[0].light_angle_offset;
    float diffuse = 0.0;
    float specular = 0.0;
    for (int i = 0; i < N_LEDS; i++) {
        vec3 to_light = spot_lights[i].position - frag_position;
        float inv_d = inversesqrt(max(dot(to_light, to_light), 1e-10));
        vec3 l = to_light * inv_d;
        float cos_t = max(-dot(l, led_axis), 0.0);
        float cone = clamp(cos_t * las + lao, 0.0, 1.0);
        float ndl = max(dot(n, l), 0.0);
        float irradiance = LED_LOBE(cos_t) * cone * ndl * (inv_d * inv_d);
        vec3 h = l + v;
        h *= inversesqrt(max(dot(h, h), 1e-20));
#ifdef WET_SPARKLE
        float irradiance_s = LED_LOBE(cos_t) * cone * max(dot(ns, l), 0.0) * (inv_d * inv_d);
        float ndh = max(dot(ns, h), 0.0);
#else
        float irradiance_s = irradiance;
        float ndh = max(dot(n, h), 0.0);
#endif
        float vdh = max(dot(v, h), 1e-2);
        float t = ndh * ndh * (a2 - 1.0) + 1.0;
        float x = 1.0 - vdh;
        float x2 = x * x;
        float F = F0 + (1.0 - F0) * x2 * x2 * x;
        // GGX D = a2 / (pi t^2); Kelemen visibility ~ 1 / (4 (v.h)^2): one division.
#ifdef WRAP
        // translucent mucosa: wrapped diffuse (n.l + w) / (1 + w) softens the shading
        float ndl_wrap = max((dot(n, l) + WRAP) / (1.0 + WRAP), 0.0);
        diffuse += LED_LOBE(cos_t) * cone * ndl_wrap * (inv_d * inv_d) * (1.0 - F);
#else
        diffuse += irradiance * (1.0 - F);
#endif
        float tv = t * vdh;
        specular += irradiance_s * F / (tv * tv);
    }
    specular *= a2 * 0.25 / PI;
#ifdef WET_SPARKLE
    specular *= spec_gain;
#endif
    vec3 radiance = spot_lights[0].color * spot_lights[0].intensity * (LED_REF_DIST * LED_REF_DIST);
    vec3 color = ambient_light * albedo + radiance * (albedo * diffuse + SPECULAR * PI * specular);
    float path = 0.0;
#ifdef TURBID_MEDIUM
    color = through_medium(color, cam_pos, frag_position, path);
#endif
    color = max(EXPOSURE * color - vec3(BLACK_LEVEL), 0.0) / (1.0 - BLACK_LEVEL);
    color = vec3(1.0) - exp(-color);  // soft shoulder: highlights saturate smoothly
    frag_color = vec4(linear_to_srgb(clamp(color, 0.0, 1.0)), label_alpha(path));
}
