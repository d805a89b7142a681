// Ray-triangle intersection (Moeller-Trumbore), two-sided. The arithmetic is `precise` so that no
// device contracts it into fused multiply-adds: lavapipe and NVIDIA then round alike, and the CPU
// mirror (`traverse::intersect`) reproduces it. Degenerate triangles (det == 0) never hit.
bool intersect_triangle(vec3 o, vec3 d, vec3 v0, vec3 v1, vec3 v2, out float t, out float u, out float v) {
    precise vec3 e1 = v1 - v0;
    precise vec3 e2 = v2 - v0;
    precise vec3 pv = cross(d, e2);
    precise float det = dot(e1, pv);
    t = 0.0; u = 0.0; v = 0.0;
    if (det == 0.0 || isnan(det)) return false;
    precise float inv_det = 1.0 / det;
    precise vec3 tv = o - v0;
    precise float uu = dot(tv, pv) * inv_det;
    if (!(uu >= 0.0 && uu <= 1.0)) return false;
    precise vec3 qv = cross(tv, e1);
    precise float vv = dot(d, qv) * inv_det;
    if (!(vv >= 0.0 && uu + vv <= 1.0)) return false;
    precise float tt = dot(e2, qv) * inv_det;
    t = tt; u = uu; v = vv;
    return true;
}
