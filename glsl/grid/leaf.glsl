// The leaf level of the two-level grid: how finely a top cell is subdivided and which of its leaf
// cells a triangle is inserted into. Host mirror: `grid::two_level::leaf` (same f32 operations in
// the same order; every operation here is an add, multiply or compare, which Vulkan rounds
// correctly, so host and device agree bit for bit).
#define MAX_LEAF_RES 255u

// Leaf resolution of a top cell holding `n` references, packed as x | y << 8 | z << 16 (0: the
// cell is empty and has no leaf level). The cell gets about density * n leaf cells: r per axis
// with r^m <= density * n over its m non-flat axes, the largest such r up to MAX_LEAF_RES, then
// each axis scaled by its share of the longest cell side, so leaf cells stay near cubic.
uint leaf_resolution(GridParams g, uint n, float density) {
    if (n == 0u) return 0u;
    vec3 cell = g.cell.xyz;
    uint m = uint(cell.x > 0.0) + uint(cell.y > 0.0) + uint(cell.z > 0.0);
    if (m == 0u) return 1u | (1u << 8) | (1u << 16);
    precise float x = density * float(n);
    // A float estimate, then exact integer corrections (the estimate may round either way).
    uint r = uint(clamp(floor(pow(max(x, 1.0), 1.0 / float(m))), 1.0, float(MAX_LEAF_RES)));
    for (int i = 0; i < 8 && r > 1u && float(m == 1u ? r : (m == 2u ? r * r : r * r * r)) > x; ++i) r -= 1u;
    for (int i = 0; i < 8 && r < MAX_LEAF_RES; ++i) {
        uint q = r + 1u;
        if (float(m == 1u ? q : (m == 2u ? q * q : q * q * q)) > x) break;
        r = q;
    }
    float cmax = max(cell.x, max(cell.y, cell.z));
    uvec3 res = uvec3(1u);
    for (int a = 0; a < 3; ++a) {
        if (cell[a] > 0.0) {
            // Largest k in [1, r] with k * cmax <= r * cell[a].
            precise float lim = float(r) * cell[a];
            uint k = uint(clamp(floor(lim / cmax), 1.0, float(r)));
            for (int i = 0; i < 4 && k > 1u && float(k) * cmax > lim; ++i) k -= 1u;
            for (int i = 0; i < 4 && k < r && float(k + 1u) * cmax <= lim; ++i) k += 1u;
            res[a] = k;
        }
    }
    return res.x | (res.y << 8) | (res.z << 16);
}

uvec3 unpack_leaf_res(uint packed) {
    return uvec3(packed & 0xffu, (packed >> 8) & 0xffu, (packed >> 16) & 0xffu);
}

// Lower corner of top cell c.
vec3 top_cell_lo(GridParams g, uvec3 c) {
    precise vec3 lo = g.bmin.xyz + vec3(c) * g.cell.xyz;
    return lo;
}

// Top cell id -> its integer coordinate.
uvec3 top_cell_coord(GridParams g, uint id) {
    return uvec3(id % g.res.x, (id / g.res.x) % g.res.y, id / (g.res.x * g.res.y));
}

// The top cell's leaf space: x_leaf = (x - cell_lo) * r * inv_cell per axis, where leaf cell l is the
// unit box [l, l + 1]. Multiplications and subtractions only, so host and device agree bit for bit.
vec3 to_leaf_space(GridParams g, vec3 clo, uvec3 r, vec3 p) {
    precise vec3 linv = vec3(r) * g.inv_cell.xyz;
    precise vec3 q = (p - clo) * linv;
    return q;
}

// Separating-axis test of a triangle (in leaf space) against leaf cell l widened by the insertion
// pad: false only if an axis separates them by more than the pad plus a margin for the test's own
// rounding (4e-6 of the vertices' distance from the cell centre), so the test never drops a
// triangle that touches the cell. Axis-aligned scaling maps boxes to boxes and preserves
// overlap, so testing in leaf space is exact. Cross products are spelled out: the built-in's
// evaluation order is not specified, and the host mirror must round identically.
float sat_extent(vec3 axis, vec3 h) {
    precise float e = h.x * abs(axis.x) + h.y * abs(axis.y) + h.z * abs(axis.z);
    return e;
}
bool sat_separates(vec3 axis, vec3 v0, vec3 v1, vec3 v2, vec3 h) {
    precise float p0 = v0.x * axis.x + v0.y * axis.y + v0.z * axis.z;
    precise float p1 = v1.x * axis.x + v1.y * axis.y + v1.z * axis.z;
    precise float p2 = v2.x * axis.x + v2.y * axis.y + v2.z * axis.z;
    float r = sat_extent(axis, h);
    return min(p0, min(p1, p2)) > r || max(p0, max(p1, p2)) < -r;
}
vec3 cross_exact(vec3 a, vec3 b) {
    precise vec3 c = vec3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
    return c;
}
bool triangle_overlaps_leaf(GridParams g, uvec3 r, vec3 q0, vec3 q1, vec3 q2, ivec3 l) {
    precise vec3 centre = vec3(l) + vec3(0.5);
    precise vec3 v0 = q0 - centre;
    precise vec3 v1 = q1 - centre;
    precise vec3 v2 = q2 - centre;
    vec3 m = max(abs(v0), max(abs(v1), abs(v2)));
    precise float margin = 4e-6 * (max(m.x, max(m.y, m.z)) + 1.0);
    precise vec3 h = vec3(0.5) + vec3(g.bmin.w) * vec3(r) + vec3(margin);
    // The box's own axes: the triangle's box against the widened cell.
    if (any(greaterThan(min(v0, min(v1, v2)), h)) || any(lessThan(max(v0, max(v1, v2)), -h))) return false;
    precise vec3 e0 = v1 - v0;
    precise vec3 e1 = v2 - v1;
    precise vec3 e2 = v0 - v2;
    // The triangle's normal, then the nine edge-axis cross products.
    if (sat_separates(cross_exact(e0, e1), v0, v1, v2, h)) return false;
    for (int a = 0; a < 3; ++a) {
        vec3 u = vec3(0.0);
        u[a] = 1.0;
        if (sat_separates(cross_exact(u, e0), v0, v1, v2, h)) return false;
        if (sat_separates(cross_exact(u, e1), v0, v1, v2, h)) return false;
        if (sat_separates(cross_exact(u, e2), v0, v1, v2, h)) return false;
    }
    return true;
}

// Leaf cells of top cell c (resolution r) that a triangle with box [tlo, thi] is inserted into:
// as at the top level, the box widened by the insertion pad, which is the top level's pad in
// world units (g.bmin.w top cells = g.bmin.w * r leaf cells), and clamped to the cell's leaves.
void leaf_cell_range(GridParams g, uvec3 c, uvec3 r, vec3 tlo, vec3 thi, out ivec3 lo, out ivec3 hi) {
    vec3 clo = top_cell_lo(g, c);
    precise vec3 linv = vec3(r) * g.inv_cell.xyz;
    precise vec3 pad = vec3(g.bmin.w) * vec3(r);
    precise vec3 lo_f = (tlo - clo) * linv - pad;
    precise vec3 hi_f = (thi - clo) * linv + pad;
    vec3 top = vec3(ivec3(r) - 1);
    lo = ivec3(clamp(floor(lo_f), vec3(0.0), top));
    hi = ivec3(clamp(floor(hi_f), vec3(0.0), top));
}
