// The wavefront path tracer's shared state (host mirror: `render::path::frame`): the frame block
// bound at binding 0 (camera, environment, counts, and the device addresses of every buffer),
// the per-dispatch push constants, random numbers, sampling and the materials' BSDFs.
#include "common.glsl"
#include "addr.glsl"
layout(local_size_x_id = 0) in;
layout(constant_id = 2) const uint MODE = 0;          // 0 path, 1 direct, 2 ao, 3 normals
layout(constant_id = 3) const uint HAS_MATERIALS = 0; // else every triangle is the default grey
layout(constant_id = 4) const uint SMOOTH = 0;        // corner normals uploaded
layout(constant_id = 5) const uint HAS_EMITTERS = 0;  // emissive triangles (lit by them, no sky)
layout(constant_id = 6) const uint HAS_DIELECTRIC = 0;
layout(constant_id = 7) const uint NEE = 1;           // next-event estimation with MIS
layout(constant_id = 8) const uint HAS_TEXTURES = 0;  // diffuse textures and texture coordinates

struct Ray { vec4 o_tmin; vec4 d_tmax; };
struct Hit { float t; uint id; float u; float v; };
// A live path: its throughput, the pdf of the direction it was sampled with (0 after the camera
// and after a mirror or glass: such a direction cannot be sampled by light sampling), its pixel.
struct Path { vec4 tp_pdf; uint pixel; uint pad0; uint pad1; uint pad2; };
// tex: x 1 if the material has a diffuse texture, y width, z height, w first texel.
struct Material { vec4 kd_kind; vec4 ks_ns; vec4 ke_ior; uvec4 tex; };

layout(std430, binding = 0) readonly buffer FrameBlock {
    vec4 eye;
    vec4 corner;
    vec4 du;
    vec4 dv;
    vec4 sky_zenith;
    vec4 sky_horizon;
    vec4 ground;
    vec4 sun_dir;      // xyz towards the sun; w: cosine of its angular radius
    vec4 sun_rgb;
    uvec4 size;        // width, height, pixels, samples per pixel
    uvec4 cfg;         // seed, bounces, first bounce of Russian roulette, emissive triangles
    vec4 scalars;      // total emitted power, ray offset, ambient-occlusion radius, unused
    uvec2 verts;
    uvec2 indices;
    uvec2 normals;     // 3 octahedral-packed normals per triangle (SMOOTH)
    uvec2 mat_index;   // material per triangle (HAS_MATERIALS)
    uvec2 materials;
    uvec2 lights;      // emissive triangle ids (HAS_EMITTERS)
    uvec2 light_cdf;   // their cumulative emitted power
    uvec2 texcoords;   // 3 uv per triangle (HAS_TEXTURES)
    uvec2 texels;      // RGBA8 texels of every texture, one after another
    uvec2 rays[2];     // the two path queues' rays and paths (ping-pong between bounces)
    uvec2 paths[2];
    uvec2 hits;
    uvec2 shadow_rays;
    uvec2 shadow_hits;
    uvec2 shadow_rgb;  // what each shadow ray adds if it is unoccluded
    uvec2 sample_rgb;  // this sample's radiance per pixel
    uvec2 accum;       // the sum over samples per pixel
    uvec2 scan;        // live flags, scanned into queue positions (capacity + 1)
    uvec2 stats;       // cut rays, shadow rays, then queue length per bounce
    uvec2 work;        // {next ray, queued} of the path queue
    uvec2 shadow_work; // {next ray, queued} of the shadow queue
} f;

layout(push_constant) uniform Push {
    uint sample_index;
    uint bounce;
    uint cur;          // the queue the paths are in (0 or 1)
    uint capacity;     // paths a queue holds
    uint offset;       // first pixel of this tile (camera pass)
    uint count;        // pixels of this tile (camera pass)
    uint pad0;
    uint pad1;
} pc;

layout(buffer_reference, std430, buffer_reference_align = 16) buffer Rays { Ray v[]; };
layout(buffer_reference, std430, buffer_reference_align = 16) buffer Hits { Hit v[]; };
layout(buffer_reference, std430, buffer_reference_align = 16) buffer Paths { Path v[]; };
layout(buffer_reference, std430, buffer_reference_align = 16) buffer Vec4s { vec4 v[]; };
layout(buffer_reference, std430, buffer_reference_align = 16) readonly buffer Materials { Material v[]; };

#define CUT_ID 0xfffffffdu
#define NO_HIT 0xffffffffu
#define PI 3.14159265358979

uint item_id() {
    return linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
}

// --- random numbers: a hash of (seed, pixel, sample, bounce, dimension), so a path's numbers
// do not depend on where the queue put it, and the same seed gives the same bits.
uint pcg(uint v) {
    uint state = v * 747796405u + 2891336453u;
    uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}
float rand(uint pixel, uint dim) {
    uint h = pcg(f.cfg.x ^ pcg(pixel ^ pcg(pc.sample_index ^ pcg(pc.bounce * 64u + dim))));
    return float(h >> 8) * (1.0 / 16777216.0);
}

// --- scene
#define SCENE_VERTS f.verts
#define SCENE_INDICES f.indices
#include "scene.glsl"
vec3 oct_decode(uint p) {
    vec2 e = vec2(float(int(p << 16) >> 16), float(int(p) >> 16)) / 32767.0;
    vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    if (n.z < 0.0) n.xy = (1.0 - abs(n.yx)) * mix(vec2(-1.0), vec2(1.0), greaterThanEqual(n.xy, vec2(0.0)));
    return normalize(n);
}
Material material_of(uint t) {
    if (HAS_MATERIALS == 0u) return Material(vec4(0.75, 0.75, 0.75, 0.0), vec4(0.0), vec4(0.0, 0.0, 0.0, 1.5), uvec4(0u));
    return Materials(f.materials).v[RoU32s(f.mat_index).v[t]];
}
// Texel (x, y) of texture `t`, wrapped, decoded from sRGB to linear.
vec3 texel(uvec4 t, int x, int y) {
    int w = int(t.y), h = int(t.z);
    x = ((x % w) + w) % w;
    y = ((y % h) + h) % h;
    vec4 c = unpackUnorm4x8(RoU32s(f.texels).v[t.w + uint(y * w + x)]);
    return pow(c.rgb, vec3(2.2));
}
// Bilinear lookup at uv (repeating; v up, as OBJ's vt).
vec3 texture_at(uvec4 t, vec2 uv) {
    vec2 p = vec2(uv.x, 1.0 - uv.y) * vec2(t.yz) - 0.5;
    vec2 b = floor(p);
    vec2 fr = p - b;
    int x = int(b.x), y = int(b.y);
    return mix(mix(texel(t, x, y), texel(t, x + 1, y), fr.x), mix(texel(t, x, y + 1), texel(t, x + 1, y + 1), fr.x), fr.y);
}
float luminance(vec3 c) { return dot(c, vec3(0.2126, 0.7152, 0.0722)); }

// --- environment: black in a scene lit by its own emitters; otherwise a sky (zenith to horizon,
// a ground colour below) and a sun of small angular radius.
vec3 sky(vec3 d) {
    float up = d.y;
    return up >= 0.0 ? mix(f.sky_horizon.rgb, f.sky_zenith.rgb, sqrt(up)) : f.ground.rgb;
}
float sun_pdf() { return 1.0 / (2.0 * PI * (1.0 - f.sun_dir.w)); }
bool has_sun() { return HAS_EMITTERS == 0u && any(greaterThan(f.sun_rgb.rgb, vec3(0.0))) && f.sun_dir.w < 1.0; }

// --- sampling
void basis(vec3 n, out vec3 t, out vec3 b) {
    float s = n.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (s + n.z);
    float c = n.x * n.y * a;
    t = vec3(1.0 + s * n.x * n.x * a, s * c, -s * n.x);
    b = vec3(c, s + n.y * n.y * a, -n.y);
}
vec3 around(vec3 n, vec3 local) {
    vec3 t, b;
    basis(n, t, b);
    return normalize(local.x * t + local.y * b + local.z * n);
}
vec3 cosine_dir(vec3 n, float u1, float u2) {
    float r = sqrt(u1), phi = 2.0 * PI * u2;
    return around(n, vec3(r * cos(phi), r * sin(phi), sqrt(max(0.0, 1.0 - u1))));
}
vec3 cone_dir(vec3 axis, float cos_max, float u1, float u2) {
    float c = 1.0 - u1 * (1.0 - cos_max);
    float s = sqrt(max(0.0, 1.0 - c * c)), phi = 2.0 * PI * u2;
    return around(axis, vec3(s * cos(phi), s * sin(phi), c));
}
float mis(float a, float b) { return a * a / (a * a + b * b); }

// --- the glossy BSDF: Lambert Kd plus a normalised Phong lobe Ks of exponent Ns, each sampled
// in proportion to its luminance.
float lobe_prob(Material m) {
    float d = luminance(m.kd_kind.rgb), s = luminance(m.ks_ns.rgb);
    return d + s > 0.0 ? s / (d + s) : 0.0;
}
vec3 glossy_eval(Material m, vec3 n, vec3 wo, vec3 wi, out float pdf) {
    float cos_i = dot(n, wi);
    pdf = 0.0;
    if (cos_i <= 0.0) return vec3(0.0);
    float ps = lobe_prob(m);
    float ns = m.ks_ns.w;
    vec3 r = reflect(-wo, n);
    float ca = max(dot(r, wi), 0.0);
    float lobe = pow(ca, ns);
    pdf = (1.0 - ps) * cos_i / PI + ps * (ns + 1.0) / (2.0 * PI) * lobe;
    return m.kd_kind.rgb / PI + m.ks_ns.rgb * (ns + 2.0) / (2.0 * PI) * lobe;
}
vec3 glossy_sample(Material m, vec3 n, vec3 wo, float u0, float u1, float u2) {
    if (u0 >= lobe_prob(m)) return cosine_dir(n, u1, u2);
    float ns = m.ks_ns.w;
    float c = pow(u1, 1.0 / (ns + 1.0));
    float s = sqrt(max(0.0, 1.0 - c * c)), phi = 2.0 * PI * u2;
    return around(reflect(-wo, n), vec3(s * cos(phi), s * sin(phi), c));
}
float fresnel(float cos_i, float eta) {
    float s2 = eta * eta * (1.0 - cos_i * cos_i);
    if (s2 >= 1.0) return 1.0;
    float cos_t = sqrt(1.0 - s2);
    float rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    float rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    return 0.5 * (rs * rs + rp * rp);
}
