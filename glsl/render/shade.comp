#version 460
// Path tracer pass 3, every bounce: for each queued path, its hit (from the extend pass) is
// shaded. Emission (MIS-weighted against light sampling) and, on a miss, the environment go to
// the pixel; a light sample (an emissive triangle chosen by power, or the sun) becomes a shadow
// ray carrying what it adds if unoccluded; the BSDF is sampled for the next ray; Russian roulette
// after a few bounces. The live flag goes to the compaction's scan.
#include "path.glsl"

// Radiance arriving along a ray that left the scene, MIS-weighted where the sun could also have
// been light-sampled (pdf_prev > 0).
vec3 environment(vec3 d, float pdf_prev) {
    if (HAS_EMITTERS != 0u) return vec3(0.0);
    vec3 l = sky(d);
    if (has_sun() && dot(d, f.sun_dir.xyz) >= f.sun_dir.w) {
        float w = (NEE != 0u && pdf_prev > 0.0) ? mis(pdf_prev, sun_pdf()) : 1.0;
        l += w * f.sun_rgb.rgb;
    }
    return l;
}

// Solid-angle pdf with which light sampling picks the point at distance t on emissive triangle
// `tri` seen along d: its power share times dist^2 / (area cos), where the area cancels.
float light_pdf(uint tri, vec3 d, float t, vec3 ng, vec3 ke) {
    float cos_l = abs(dot(ng, d));
    if (cos_l <= 0.0 || f.scalars.x <= 0.0) return 0.0;
    return luminance(ke) * t * t / (f.scalars.x * cos_l);
}

// Picks an emissive triangle by its power (binary search over the cumulative power).
uint pick_light(float u) {
    RoF32s cdf = RoF32s(f.light_cdf);
    uint n = f.cfg.w;
    float x = u * cdf.v[n - 1u];
    uint lo = 0u, hi = n - 1u;
    while (lo < hi) {
        uint mid = (lo + hi) >> 1u;
        if (cdf.v[mid] > x) hi = mid; else lo = mid + 1u;
    }
    return RoU32s(f.lights).v[lo];
}

void set_shadow(uint i, vec3 o, vec3 d, float tmax, vec3 rgb) {
    Rays(f.shadow_rays).v[i] = Ray(vec4(o, 0.0), vec4(d, tmax));
    Vec4s(f.shadow_rgb).v[i] = vec4(rgb, 1.0);
    atomicAdd(U32s(f.stats).v[1], 1u);
}

void main() {
    uint i = item_id();
    uint queued = U32s(f.work).v[1];
    if (i == 0u) {
        U32s sw = U32s(f.shadow_work);
        sw.v[0] = 0u;
        sw.v[1] = queued;
    }
    if (i >= queued) return;
    Path p = Paths(f.paths[pc.cur]).v[i];
    Ray r = Rays(f.rays[pc.cur]).v[i];
    Hit h = Hits(f.hits).v[i];
    Vec4s px = Vec4s(f.sample_rgb);
    vec3 tp = p.tp_pdf.rgb;
    vec3 d = r.d_tmax.xyz;
    // No shadow ray unless one is made below (an invalid interval: tmin > tmax).
    Rays(f.shadow_rays).v[i] = Ray(vec4(0.0, 0.0, 0.0, 1.0), vec4(0.0, 0.0, 1.0, 0.0));
    Vec4s(f.shadow_rgb).v[i] = vec4(0.0);
    U32s alive = U32s(f.scan);
    alive.v[i] = 0u;
    if (h.id == CUT_ID) {
        atomicAdd(U32s(f.stats).v[0], 1u);
        return;
    }
    if (h.id == NO_HIT) {
        if (MODE == 0u || MODE == 1u) px.v[p.pixel] += vec4(tp * environment(d, p.tp_pdf.w), 0.0);
        return;
    }
    vec3 a, b, c;
    load_triangle(h.id, a, b, c);
    vec3 ng = normalize(cross(b - a, c - a));
    vec3 pos = (1.0 - h.u - h.v) * a + h.u * b + h.v * c;
    vec3 ns = ng;
    if (SMOOTH != 0u) {
        RoU32s nb = RoU32s(f.normals);
        ns = normalize((1.0 - h.u - h.v) * oct_decode(nb.v[3u * h.id]) + h.u * oct_decode(nb.v[3u * h.id + 1u])
                       + h.v * oct_decode(nb.v[3u * h.id + 2u]));
    }
    if (MODE == 3u) {
        px.v[p.pixel] += vec4(ns * 0.5 + 0.5, 0.0);
        return;
    }
    bool front = dot(ng, d) < 0.0;
    vec3 n_geo = front ? ng : -ng;      // facing the incoming ray
    vec3 n = dot(ns, n_geo) < 0.0 ? -ns : ns;
    vec3 wo = -d;
    float eps = f.scalars.y;
    if (MODE == 2u) {
        vec3 wi = cosine_dir(n, rand(p.pixel, 0u), rand(p.pixel, 1u));
        set_shadow(i, pos + n_geo * eps, wi, f.scalars.z, vec3(1.0));
        return;
    }
    Material m = material_of(h.id);
    if (HAS_TEXTURES != 0u && m.tex.x != 0u) {
        RoF32s uv = RoF32s(f.texcoords);
        uint k = 6u * h.id;
        vec2 t = (1.0 - h.u - h.v) * vec2(uv.v[k], uv.v[k + 1u]) + h.u * vec2(uv.v[k + 2u], uv.v[k + 3u])
                 + h.v * vec2(uv.v[k + 4u], uv.v[k + 5u]);
        m.kd_kind.rgb *= texture_at(m.tex, t);
    }
    // Emission, two-sided; weighted against light sampling unless the direction could not have
    // been light-sampled.
    vec3 ke = m.ke_ior.rgb;
    if (HAS_EMITTERS != 0u && any(greaterThan(ke, vec3(0.0)))) {
        float w = 1.0;
        if (NEE != 0u && p.tp_pdf.w > 0.0) w = mis(p.tp_pdf.w, light_pdf(h.id, d, h.t, ng, ke));
        px.v[p.pixel] += vec4(tp * ke * w, 0.0);
    }
    if (pc.bounce >= f.cfg.y) return;
    uint kind = uint(m.kd_kind.w);
    vec3 off = pos + n_geo * eps;
    // Light sampling (glossy surfaces only: a mirror or glass reflects no sampled light).
    if (NEE != 0u && kind == 0u && (HAS_EMITTERS != 0u || has_sun())) {
        vec3 wi;
        float dist, pdf_l;
        vec3 le;
        if (HAS_EMITTERS != 0u) {
            uint lt = pick_light(rand(p.pixel, 2u));
            vec3 la, lb, lc;
            load_triangle(lt, la, lb, lc);
            float su = sqrt(rand(p.pixel, 3u)), sv = rand(p.pixel, 4u);
            vec3 q = (1.0 - su) * la + su * (1.0 - sv) * lb + su * sv * lc;
            vec3 to = q - off;
            dist = length(to);
            wi = to / max(dist, 1e-30);
            le = material_of(lt).ke_ior.rgb;
            pdf_l = light_pdf(lt, wi, dist, normalize(cross(lb - la, lc - la)), le);
            dist *= 1.0 - 1e-4;
        } else {
            wi = cone_dir(f.sun_dir.xyz, f.sun_dir.w, rand(p.pixel, 2u), rand(p.pixel, 3u));
            dist = uintBitsToFloat(0x7f800000u);
            le = f.sun_rgb.rgb;
            pdf_l = sun_pdf();
        }
        float pdf_b;
        vec3 fr = glossy_eval(m, n, wo, wi, pdf_b);
        float cos_i = dot(n, wi);
        if (pdf_l > 0.0 && cos_i > 0.0 && dot(n_geo, wi) > 0.0 && any(greaterThan(fr, vec3(0.0)))) {
            vec3 contrib = tp * fr * cos_i * le / pdf_l * mis(pdf_l, pdf_b);
            set_shadow(i, off, wi, dist, contrib);
        }
    }
    // The next direction.
    vec3 wi;
    float pdf = 0.0;
    if (kind == 1u) {
        wi = reflect(d, n);
        tp *= m.ks_ns.rgb;
    } else if (HAS_DIELECTRIC != 0u && kind == 2u) {
        float eta = front ? 1.0 / m.ke_ior.w : m.ke_ior.w;
        float cos_i = dot(wo, n);
        float fr = fresnel(cos_i, eta);
        if (rand(p.pixel, 5u) < fr) {
            wi = reflect(d, n);
        } else {
            wi = refract(d, n, eta);
            off = pos - n_geo * eps;
        }
    } else {
        wi = glossy_sample(m, n, wo, rand(p.pixel, 5u), rand(p.pixel, 6u), rand(p.pixel, 7u));
        vec3 fr = glossy_eval(m, n, wo, wi, pdf);
        if (pdf <= 0.0) return;
        tp *= fr * dot(n, wi) / pdf;
        // A direction above the shading normal's hemisphere but below the surface (smooth
        // normals tilt away from the facets) is mirrored across the surface rather than lost, so
        // scattering conserves energy (a white object under a uniform sky stays invisible).
        float below = dot(n_geo, wi);
        if (below <= 0.0) wi = normalize(wi - 2.0 * below * n_geo);
    }
    if (kind == 1u && dot(n_geo, wi) <= 0.0) wi = normalize(wi - 2.0 * dot(n_geo, wi) * n_geo);
    if (pc.bounce + 1u >= f.cfg.z) {
        float q = min(max(tp.r, max(tp.g, tp.b)), 0.95);
        if (rand(p.pixel, 8u) >= q) return;
        tp /= q;
    }
    if (!any(greaterThan(tp, vec3(0.0))) || any(isnan(tp)) || any(isinf(tp))) return;
    Paths(f.paths[pc.cur]).v[i] = Path(vec4(tp, pdf), p.pixel, 0u, 0u, 0u);
    Rays(f.rays[pc.cur]).v[i] = Ray(vec4(off, 0.0), vec4(wi, uintBitsToFloat(0x7f800000u)));
    alive.v[i] = 1u;
}
