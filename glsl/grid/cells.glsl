// Triangle-to-cell mapping shared by the count and write stages (host mirror:
// `grid::params::GridParams::cell_range`). The range is the triangle's bounding box widened by
// `pad` cells on each side, so that a triangle touching a cell plane, or lying in one, is inserted
// on both sides and float error between insertion and traversal can never drop a hit.
void triangle_cell_range(GridParams g, vec3 a, vec3 b, vec3 c, out ivec3 lo, out ivec3 hi) {
    precise vec3 lo_f = (min(a, min(b, c)) - g.bmin.xyz) * g.inv_cell.xyz - vec3(g.bmin.w);
    precise vec3 hi_f = (max(a, max(b, c)) - g.bmin.xyz) * g.inv_cell.xyz + vec3(g.bmin.w);
    // Clamped as floats before the conversion: a cell coordinate beyond the int range (a huge pad
    // in a scene with huge coordinates) must saturate, not wrap.
    vec3 top = vec3(ivec3(g.res.xyz) - 1);
    lo = ivec3(clamp(floor(lo_f), vec3(0.0), top));
    hi = ivec3(clamp(floor(hi_f), vec3(0.0), top));
}

// A triangle is spanning where its padded box covers at least a quarter of the grid's largest
// cross-section (and two cells): a wall or a floor of the scene's size. Such a triangle is listed in
// so many cells that every ray crossing them tests it, often more than once, and the cells it
// fills cannot be skipped as empty; the structure instead keeps it in a short list that every ray
// tests once before its walk (grid/spanning.comp). Host mirror: `grid::params::spanning_cut`.
uint spanning_cut(uvec3 r) {
    uint face = max(r.x * r.y, max(r.y * r.z, r.x * r.z));
    return max(face / 4u, 2u);
}

// A triangle whose edge vectors have an exactly zero cross product in float (repeated vertices,
// exactly collinear vertices, a point) is never inserted, so it can never be hit: after the
// watertight test's shear its rounded 2D image need not be degenerate any more.
bool degenerate_triangle(vec3 a, vec3 b, vec3 c) {
    precise vec3 e1 = b - a;
    precise vec3 e2 = c - a;
    precise vec3 n = cross(e1, e2);
    return all(equal(n, vec3(0.0)));
}
