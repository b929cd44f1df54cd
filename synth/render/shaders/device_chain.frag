#version 330 core
// The device chain (synth.effects) as full-screen passes: synth.render.device_chain compiles
// this file once per pass, with a header of #defines (PASS_* selects the pass; VIGNETTING,
// CHROMATIC, SENSOR_BLUR, NOISE, EXPOSURE, SPECULAR, COLOR_RESPONSE select the effects).
// Pixel (x, y) is column x of row y of the frame as NumPy holds it (row 0 uploaded first),
// centres at integers as in OpenCV. Float targets hold (linear rgb * mask, mask), zero
// outside the image circle, as the NumPy chain zeroes every effect's output there.
// Each pass's NumPy reference is named beside it.

out vec4 frag;
uniform ivec2 size;            // (W, H) of the frame

ivec2 pixel() { return ivec2(gl_FragCoord.xy); }

// cv2.BORDER_REFLECT ("fedcba|abcdefgh|hgfedcb"): the index of the sample at i in [0, n)
int reflect_index(int i, int n)
{
    if (n == 1) return 0;
    for (int k = 0; k < 4; ++k) {
        if (i < 0) i = -i - 1;
        else if (i >= n) i = 2 * n - i - 1;
        else break;
    }
    return clamp(i, 0, n - 1);
}

#if defined(PASS_BLUR_H) || defined(PASS_FINISH) || defined(PASS_HALO_H) || defined(PASS_FINAL)
uniform float weights[64];     // cv2.getGaussianKernel's centre and right half: weights[0] at the centre
uniform int radius;            // taps on each side (kernel size 2 radius + 1)
#endif

#ifdef PASS_DECODE
// synth.effects.color.to_linear, then 1. vignetting (synth.effects.vignetting: the gain image)
uniform sampler2D rgb8;        // the distorted frame, RGB8 (normalised)
uniform sampler2D valid;       // R8: 1 inside the image circle
#ifdef VIGNETTING
uniform sampler2D vignetting_gain;  // R32F: the gain image of synth.effects.vignetting
#endif
void main()
{
    ivec2 p = pixel();
    float m = texelFetch(valid, p, 0).r > 0.5 ? 1.0 : 0.0;
    vec3 code = floor(texelFetch(rgb8, p, 0).rgb * 255.0 + 0.5);
    vec3 lin = pow(code / 255.0, vec3(2.2));
#ifdef VIGNETTING
    lin *= texelFetch(vignetting_gain, p, 0).r;
#endif
    frag = vec4(lin * m, m);
}
#endif

#ifdef PASS_CHROMATIC
// 4. lateral chromatic aberration (synth.effects.chromatic): R sampled at c + (p - c) / (1 + k),
// B at c + (p - c) / (1 - k), bilinear, the border replicated
uniform sampler2D src;
uniform vec2 centre;
uniform float k;
float bilinear(int channel, vec2 q)
{
    vec2 f = floor(q);
    vec2 t = q - f;
    ivec2 i0 = ivec2(f);
    ivec2 hi = size - 1;
    float a = texelFetch(src, clamp(i0, ivec2(0), hi), 0)[channel];
    float b = texelFetch(src, clamp(i0 + ivec2(1, 0), ivec2(0), hi), 0)[channel];
    float c = texelFetch(src, clamp(i0 + ivec2(0, 1), ivec2(0), hi), 0)[channel];
    float d = texelFetch(src, clamp(i0 + ivec2(1, 1), ivec2(0), hi), 0)[channel];
    return mix(mix(a, b, t.x), mix(c, d, t.x), t.y);
}
void main()
{
    ivec2 p = pixel();
    vec4 here = texelFetch(src, p, 0);
    float m = here.a;
    vec2 d = vec2(p) - centre;
    float r = bilinear(0, centre + d / (1.0 + k));
    float b = bilinear(2, centre + d / (1.0 - k));
    frag = vec4(vec3(r, here.g, b) * m, m);
}
#endif

#if defined(PASS_BLUR_H) || defined(PASS_HALO_H)
// the horizontal half of synth.effects.filters.masked_gaussian: (numerator, denominator) sums
uniform sampler2D src;
void main()
{
    ivec2 p = pixel();
    vec4 acc = weights[0] * texelFetch(src, p, 0);
    for (int j = 1; j <= radius; ++j) {
        acc += weights[j] * (texelFetch(src, ivec2(reflect_index(p.x - j, size.x), p.y), 0)
                             + texelFetch(src, ivec2(reflect_index(p.x + j, size.x), p.y), 0));
    }
    frag = acc;
}
#endif

#if defined(PASS_FINISH) || defined(PASS_FINAL)
vec4 vertical_sum(sampler2D s, ivec2 p)
{
    vec4 acc = weights[0] * texelFetch(s, p, 0);
    for (int j = 1; j <= radius; ++j) {
        acc += weights[j] * (texelFetch(s, ivec2(p.x, reflect_index(p.y - j, size.y)), 0)
                             + texelFetch(s, ivec2(p.x, reflect_index(p.y + j, size.y)), 0));
    }
    return acc;
}
#endif

#ifdef PASS_FINISH
// 5. sensor blur (the vertical half, then numerator / denominator inside the mask),
// 6. noise, 7. exposure; without SPECULAR also 9. colour response and the 8-bit encoding
uniform sampler2D src;
uniform sampler2D valid;
#ifdef NOISE
uniform uint noise_key;        // synth.effects.noise.gl_noise_key(seed, frame_index)
uniform float noise_gain;
uniform float read_var;        // read_std^2
#endif
#ifdef EXPOSURE
uniform float exposure_gain;
#endif

// synth.effects.noise.hash_normals: pcg3d (Jarzynski and Olano 2020) and Box-Muller
uvec3 pcg3d(uvec3 v)
{
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.z; v.y += v.z * v.x; v.z += v.x * v.y;
    v ^= v >> 16u;
    v.x += v.y * v.z; v.y += v.z * v.x; v.z += v.x * v.y;
    return v;
}
vec3 normals(ivec2 p, uint key)
{
    uvec3 a = pcg3d(uvec3(uint(p.x), uint(p.y), key));
    uvec3 b = pcg3d(a ^ uvec3(0x9E3779B9u, 0x85EBCA6Bu, 0xC2B2AE35u));
    vec4 u = (vec4(float(a.x >> 8u), float(a.y >> 8u), float(a.z >> 8u), float(b.x >> 8u)) + 0.5) * (1.0 / 16777216.0);
    vec2 r = sqrt(-2.0 * log(u.xz));
    const float TWO_PI = 6.28318530717958647692;
    return vec3(r.x * cos(TWO_PI * u.y), r.x * sin(TWO_PI * u.y), r.y * cos(TWO_PI * u.w));
}

vec3 linear_after_exposure(ivec2 p, out float m)
{
    m = texelFetch(valid, p, 0).r > 0.5 ? 1.0 : 0.0;
#ifdef SENSOR_BLUR
    vec4 acc = vertical_sum(src, p);
    vec3 lin = m > 0.5 ? acc.rgb / max(acc.a, 1e-6) : vec3(0.0);
#else
    vec3 lin = texelFetch(src, p, 0).rgb;
#endif
#ifdef NOISE
    lin += sqrt(noise_gain * max(lin, 0.0) + read_var) * normals(p, noise_key);
#endif
#ifdef EXPOSURE
    lin *= exposure_gain;
#endif
    return lin * m;
}
#endif

#if defined(PASS_FINISH) || defined(PASS_FINAL)
#ifdef COLOR_RESPONSE
uniform vec3 white_balance;
uniform float saturation;
uniform vec3 gamma;
uniform float black_point;
uniform float white_clip;      // 0: off
#endif
// 9. colour response (synth.effects.color_response), then synth.effects.color.to_uint8
vec4 encode(vec3 lin, float m)
{
    vec3 x = lin;
#ifdef COLOR_RESPONSE
    x *= white_balance;
    if (saturation != 1.0) {
        float y = dot(x, vec3(0.2126, 0.7152, 0.0722));
        x = y + saturation * (x - y);
    }
    x = max(x, 0.0);
    if (black_point == 0.0) {
        x = pow(x, 2.2 / gamma);
    } else {
        vec3 e = max(pow(x, 1.0 / gamma) - black_point, 0.0) / (1.0 - black_point);
        x = pow(e, vec3(2.2));
    }
    if (white_clip > 0.0) {
        float mx = max(lin.r, max(lin.g, lin.b));
        float w = clamp((mx - white_clip) / (1.0 - white_clip), 0.0, 1.0);
        x = x + w * (1.0 - x);
    }
#endif
    vec3 code = floor(pow(clamp(x, 0.0, 1.0), vec3(1.0 / 2.2)) * 255.0 + 0.5);
    return vec4(code * m / 255.0, 1.0);
}
#endif

#ifdef PASS_FINISH
void main()
{
    ivec2 p = pixel();
    float m;
    vec3 lin = linear_after_exposure(p, m);
#ifdef SPECULAR
    frag = vec4(lin, m);       // to the halo passes and the final pass
#else
    frag = encode(lin, m);
#endif
}
#endif

#ifdef PASS_HALO_SOURCE
// 8. specular (synth.effects.specular): the excess over the threshold, masked
uniform sampler2D src;
uniform float threshold;
void main()
{
    vec4 here = texelFetch(src, pixel(), 0);
    float excess = max(max(here.r, max(here.g, here.b)) - threshold, 0.0);
    frag = vec4(excess * here.a, here.a, 0.0, 0.0);
}
#endif

#ifdef PASS_FINAL
// 8. specular: the highlight turns white, the halo (masked Gaussian of the excess) is added;
// then 9. colour response and the encoding
uniform sampler2D src;         // linear after exposure (rgb, mask)
uniform sampler2D halo_h;      // the halo's horizontal sums (numerator, denominator)
uniform float threshold;
uniform float softness;
uniform float halo_strength;
void main()
{
    ivec2 p = pixel();
    vec4 here = texelFetch(src, p, 0);
    float m = here.a;
    vec3 lin = here.rgb;
    float excess = max(max(lin.r, max(lin.g, lin.b)) - threshold, 0.0);
    float w = min(excess / softness, 1.0);
    vec3 out_lin = lin * (1.0 - w) + w;
    if (halo_strength > 0.0 && radius > 0) {
        vec4 acc = vertical_sum(halo_h, p);
        out_lin += halo_strength * (m > 0.5 ? acc.r / max(acc.g, 1e-6) : 0.0);
    }
    frag = encode(out_lin * m, m);
}
#endif
