// Grid resolution from the paper's equation 1, N_a = d_a * cbrt(k P / V), extended to flat and
// thin scenes: the grid aims for k*P cubic cells; an axis that would get less than one cell gets
// exactly one, and the remaining axes share the k*P cells (N_a = d_a * (k P / prod d)^(1/m) over
// the m remaining axes). The rule is continuous: at the point where an axis drops to one cell both
// forms give the same count. The host mirror is `grid::params::resolution`.
// n.x * n.y * n.z > cap, without overflowing 32 bits.
bool cells_exceed(uvec3 n, uint cap) {
    if (n.x > cap / n.y) return true;
    return n.x * n.y > cap / n.z;
}

uvec3 grid_resolution(vec3 ext, uint tris, float density, uint max_cells, out bool clamped) {
    clamped = false;
    bvec3 live = greaterThan(ext, vec3(0.0));
    float target = max(density * float(tris), 1.0);
    float s = 0.0;
    for (int iter = 0; iter < 3; ++iter) {
        float m = 0.0;
        float prod = 1.0;
        for (int a = 0; a < 3; ++a) {
            if (live[a]) { m += 1.0; prod *= ext[a]; }
        }
        if (m == 0.0) break;
        s = pow(target / prod, 1.0 / m);
        bool changed = false;
        for (int a = 0; a < 3; ++a) {
            if (live[a] && ext[a] * s < 1.0) { live[a] = false; changed = true; }
        }
        if (!changed) break;
    }
    vec3 nf = vec3(1.0);
    float total = 1.0;
    float m = 0.0;
    for (int a = 0; a < 3; ++a) {
        if (live[a]) { nf[a] = max(1.0, floor(ext[a] * s)); m += 1.0; }
        total *= nf[a];
    }
    if (total > float(max_cells) && m > 0.0) {
        clamped = true;
        s *= pow(float(max_cells) / total, 1.0 / m);
        for (int a = 0; a < 3; ++a) {
            if (live[a]) nf[a] = max(1.0, floor(ext[a] * s));
        }
    }
    uvec3 n = uvec3(min(nf, vec3(float(max_cells))));
    // Float rounding can leave the product a little above the cap: shave the largest axis.
    for (int i = 0; i < 64 && cells_exceed(n, max_cells); ++i) {
        clamped = true;
        if (n.x >= n.y && n.x >= n.z) n.x -= 1u;
        else if (n.y >= n.z) n.y -= 1u;
        else n.z -= 1u;
    }
    return n;
}
