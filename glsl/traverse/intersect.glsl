// Ray-triangle intersection. Both tests are two-sided, report t along the unnormalised direction
// and barycentrics (u, v) with p = (1-u-v) v0 + u v1 + v v2. Their arithmetic is `precise`, so no
// device contracts it into fused multiply-adds and the CPU mirror (`traverse::intersect`) rounds alike.
//
// INTERSECT_WATERTIGHT (Woop, Benthin and Wald 2013): translate the vertices to the ray origin,
// permute so the largest direction component is z, shear so the ray is the +z axis, then decide
// inside/outside with 2D edge functions. Neighbouring triangles evaluate a shared edge identically,
// so no ray passes between them. An edge function that rounds to exactly zero is recomputed in double
// precision (exact for products of floats) where the device has shaderFloat64 (HAS_FP64).
// INTERSECT_MT: Moeller-Trumbore, kept for comparison; it is not watertight.

#define INTERSECT_WATERTIGHT 0u
#define INTERSECT_MT 1u

struct RaySetup {
    ivec3 k;   // kx, ky, kz
    vec3 s;    // shear sx, sy and 1/d[kz]
};

RaySetup ray_setup(vec3 d) {
    vec3 ad = abs(d);
    int kz = ad.x >= ad.y ? (ad.x >= ad.z ? 0 : 2) : (ad.y >= ad.z ? 1 : 2);
    int kx = kz == 2 ? 0 : kz + 1;
    int ky = kx == 2 ? 0 : kx + 1;
    // Keep the winding: swapping kx and ky when d[kz] < 0 makes the edge-function signs agree.
    if (d[kz] < 0.0) { int tmp = kx; kx = ky; ky = tmp; }
    RaySetup r;
    r.k = ivec3(kx, ky, kz);
    precise float sz = quot(1.0, d[kz]);
    precise float sx = d[kx] * sz;
    precise float sy = d[ky] * sz;
    r.s = vec3(sx, sy, sz);
    return r;
}

bool intersect_watertight(vec3 o, RaySetup r, vec3 v0, vec3 v1, vec3 v2, out float t, out float u, out float v) {
    t = 0.0; u = 0.0; v = 0.0;
    precise vec3 a = v0 - o;
    precise vec3 b = v1 - o;
    precise vec3 c = v2 - o;
    int kx = r.k.x, ky = r.k.y, kz = r.k.z;
    precise float ax = a[kx] - r.s.x * a[kz];
    precise float ay = a[ky] - r.s.y * a[kz];
    precise float bx = b[kx] - r.s.x * b[kz];
    precise float by = b[ky] - r.s.y * b[kz];
    precise float cx = c[kx] - r.s.x * c[kz];
    precise float cy = c[ky] - r.s.y * c[kz];
    precise float eu = cx * by - cy * bx;
    precise float ev = ax * cy - ay * cx;
    precise float ew = bx * ay - by * ax;
#if HAS_FP64
    if (eu == 0.0 || ev == 0.0 || ew == 0.0) {
        precise double du = double(cx) * double(by) - double(cy) * double(bx);
        precise double dv = double(ax) * double(cy) - double(ay) * double(cx);
        precise double dw = double(bx) * double(ay) - double(by) * double(ax);
        eu = float(du);
        ev = float(dv);
        ew = float(dw);
    }
#endif
    if ((eu < 0.0 || ev < 0.0 || ew < 0.0) && (eu > 0.0 || ev > 0.0 || ew > 0.0)) return false;
    precise float det = eu + ev + ew;
    precise float az = r.s.z * a[kz];
    precise float bz = r.s.z * b[kz];
    precise float cz = r.s.z * c[kz];
    precise float tt = eu * az + ev * bz + ew * cz;
#if HAS_FP64
    // The edge functions are products of two coordinates and tt of three: beyond about 1e13 (or
    // below 1e-13) they overflow (or sink into denormals). Outside a safe range everything after the
    // shear is recomputed in double, where products of floats are exact, and rounded once.
    if (!(abs(det) >= 1e-30 && abs(det) <= 1e30 && abs(tt) <= 1e30)) {
        precise double du = double(cx) * double(by) - double(cy) * double(bx);
        precise double dv = double(ax) * double(cy) - double(ay) * double(cx);
        precise double dw = double(bx) * double(ay) - double(by) * double(ax);
        if ((du < 0.0 || dv < 0.0 || dw < 0.0) && (du > 0.0 || dv > 0.0 || dw > 0.0)) return false;
        precise double ddet = du + dv + dw;
        if (ddet == 0.0) return false;
        precise double sz = double(r.s.z);
        precise double dt = du * (sz * double(a[kz])) + dv * (sz * double(b[kz])) + dw * (sz * double(c[kz]));
        t = float(dt / ddet);
        u = float(dv / ddet);
        v = float(dw / ddet);
        return !isnan(t);
    }
#endif
    if (det == 0.0 || isnan(det)) return false;
    precise float inv_det = quot(1.0, det);
    t = tt * inv_det;
    u = ev * inv_det;
    v = ew * inv_det;
    return !isnan(t);
}

// Dot and cross products in the CPU mirror's order of operations (glam's), each product and sum
// rounded on its own: the built-in dot() and cross() leave a device free to fuse or reorder them.
float dot_rn(vec3 a, vec3 b) {
    precise float r = (a.x * b.x) + (a.y * b.y) + (a.z * b.z);
    return r;
}
vec3 cross_rn(vec3 a, vec3 b) {
    precise vec3 r = vec3(a.y * b.z - b.y * a.z, a.z * b.x - b.z * a.x, a.x * b.y - b.x * a.y);
    return r;
}

bool intersect_mt(vec3 o, vec3 d, vec3 v0, vec3 v1, vec3 v2, out float t, out float u, out float v) {
    precise vec3 e1 = v1 - v0;
    precise vec3 e2 = v2 - v0;
    precise vec3 pv = cross_rn(d, e2);
    precise float det = dot_rn(e1, pv);
    t = 0.0; u = 0.0; v = 0.0;
    if (det == 0.0 || isnan(det)) return false;
    precise float inv_det = quot(1.0, det);
    precise vec3 tv = o - v0;
    precise float uu = dot_rn(tv, pv) * inv_det;
    if (!(uu >= 0.0 && uu <= 1.0)) return false;
    precise vec3 qv = cross_rn(tv, e1);
    precise float vv = dot_rn(d, qv) * inv_det;
    if (!(vv >= 0.0 && uu + vv <= 1.0)) return false;
    precise float tt = dot_rn(e2, qv) * inv_det;
    t = tt; u = uu; v = vv;
    return true;
}
