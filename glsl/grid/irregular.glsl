// The irregular grid's build rules (host mirror: `grid::irregular::rules`, same integer steps and
// f32 operations in the same order, so host and device agree bit for bit). Included after the
// shader defines REFS0 (the two-level grid's references) and REFSP (the current merge arena).
#define COST_STEP 1.0
#define COST_TEST 1.0

// A cell while the irregular grid is built, at the slot of its first leaf cell: its box of leaf
// cells [lo, hi) packed per axis as lo | hi << 16, its top cell, and its sorted triangle ids
// (`count` from `begin`, in REFS0 if arena == 0, else in the current arena). Whether it lives is
// kept apart, in the links (glsl/grid/merge.comp). `pad` makes a cell 32 bytes, one memory
// sector per cell read.
struct MCell { uint box[3]; uint top; uint begin; uint count; uint arena; uint pad; };
layout(buffer_reference, std430, buffer_reference_align = 4) buffer MCells { MCell v[]; };

// A leaf cell's owner as the merge's owners pass writes it: the owning cell's slot, with this bit
// set when that cell holds no triangles (so the expansion, which meets mostly empty neighbours,
// reads no cell for them). The irregular build takes fewer than 2^31 leaf cells.
#define OWNER_EMPTY 0x80000000u

// A merge link (glsl/grid/merge.comp): a live slot's is its slot in the low 28 bits (the build
// takes fewer than 2^28 leaf cells), bit 28 + a set when its cell is stuck along axis a, and bit
// 31 (LOC) set when the cell is in the second cell buffer. An absorbed slot's link is its
// absorber's slot alone.
#define SLOT_MASK 0x0fffffffu
#define STUCK_ALL 0x70000000u
#define LOC 0x80000000u
uint stuck_bit(uint axis) { return 1u << (28u + axis); }

// The axes along which a cell of block `k` is stuck from the start: those where the block is one
// leaf cell across (no partner position there, ever).
uint flat_axes(uvec3 dims) {
    return (dims.x == 1u ? stuck_bit(0u) : 0u) | (dims.y == 1u ? stuck_bit(1u) : 0u)
        | (dims.z == 1u ? stuck_bit(2u) : 0u);
}

// Leaf cell `l` of top cell `top` as the merge starts from it: a cell of its own box, with the
// triangles `range` of the two-level grid's references (glsl/grid/cells_init.comp writes one per
// leaf cell; glsl/grid/merge_blocks.comp, where it replaces that pass, those it does not merge).
MCell leaf_as_cell(uvec3 l, uint top, uvec2 range) {
    MCell c;
    for (uint a = 0u; a < 3u; ++a) c.box[a] = l[a] | ((l[a] + 1u) << 16);
    c.top = top;
    c.begin = range.x;
    c.count = range.y - range.x;
    c.arena = 0u;
    c.pad = 0u;
    return c;
}

uvec3 box_lo(MCell c) { return uvec3(c.box[0], c.box[1], c.box[2]) & uvec3(0xffffu); }
uvec3 box_hi(MCell c) { return uvec3(c.box[0], c.box[1], c.box[2]) >> 16; }

// The stages after the merge: the arena the last round left current, named by the merge
// counters' word `word` (0: no round ran, and no list is in an arena).
uvec2 final_arena(uvec2 counter, uint word, uvec2 arena0, uvec2 arena1) {
    return word != 0u && RoU32s(counter).v[word] != 0u ? arena1 : arena0;
}

uint cell_ref(MCell c, uint i) {
    return c.arena == 0u ? REFS0[c.begin + i] : REFSP[c.begin + i];
}

// Surface-area factors of a top cell's leaf cells: a box of w leaf cells has surface area times
// rx ry rz of w.x w.y f.z + w.y w.z f.x + w.z w.x f.y (no division needed).
vec3 area_factors(GridParams g, uvec3 res) {
    vec3 c = g.cell.xyz;
    vec3 r = vec3(res);
    precise vec3 f = vec3(c.y * c.z * r.x, c.z * c.x * r.y, c.x * c.y * r.z);
    return f;
}

// Expected cost of a cell: the chance a ray meets it (its area) times the work of one visit.
float cell_cost(vec3 f, uvec3 w, uint n) {
    vec3 x = vec3(w);
    precise float area = x.x * x.y * f.z + x.y * x.z * f.x + x.z * x.x * f.y;
    precise float c = area * (COST_STEP + COST_TEST * float(n));
    return c;
}

bool merges(vec3 f, uvec3 a, uvec3 b, uvec3 u, uint na, uint nb, uint nu, uint cap) {
    if (na + nb > cap) return false;
    precise float split = cell_cost(f, a, na) + cell_cost(f, b, nb);
    return cell_cost(f, u, nu) <= split;
}

// Distinct ids in two sorted lists (at most the merge cap's iterations); with `write`, the sorted
// union is also stored from `dst.v[at]`.
uint union_of(MCell a, MCell b, bool write, U32s dst, uint at) {
    uint i = 0u, j = 0u, n = 0u;
    while (i < a.count || j < b.count) {
        uint x = i < a.count ? cell_ref(a, i) : 0xffffffffu;
        uint y = j < b.count ? cell_ref(b, j) : 0xffffffffu;
        uint id;
        if (j == b.count || (i < a.count && x < y)) {
            id = x;
            ++i;
        } else if (i == a.count || y < x) {
            id = y;
            ++j;
        } else {
            id = x;
            ++i;
            ++j;
        }
        if (write) dst.v[at + n] = id;
        ++n;
    }
    return n;
}

// Whether the sorted ids of `s` are all among those of `big`.
bool subset_of(MCell s, MCell big) {
    // Distinct ids: a longer list cannot fit (host mirror: `rules::subset`).
    if (s.count > big.count) return false;
    uint j = 0u;
    for (uint i = 0u; i < s.count; ++i) {
        uint x = cell_ref(s, i);
        while (j < big.count && cell_ref(big, j) < x) ++j;
        if (j == big.count || cell_ref(big, j) != x) return false;
        ++j;
    }
    return true;
}

// The pairing rule of a merge round along `axis`: a cell whose offset from its block's start is a
// multiple of twice its size there is the lower of a pair with the cell right above; one whose
// offset is an odd multiple is the upper of a pair with the cell right below. `p` is the
// partner's first leaf cell.
bool partner(LeafBlock k, uvec3 lo, uvec3 hi, uint axis, out uvec3 p, out bool lower) {
    uint s = hi[axis] - lo[axis];
    uint rel = lo[axis] - k.lmin[axis];
    uint end = k.lmin[axis] + k.dims[axis];
    p = lo;
    lower = rel % (2u * s) == 0u;
    if (lower) {
        if (hi[axis] + s > end) return false;
        p[axis] = hi[axis];
        return true;
    }
    if (rel % (2u * s) == s) {
        p[axis] = lo[axis] - s;
        return true;
    }
    return false;
}

// Sub-grids (host mirror: `rules::sub_log2` and its constants). A cell of one leaf cell with at
// least sub_min references gets s x s x s sub-cells over its box, s = 2^l the largest power of two
// up to 2^SUB_MAX_LOG2 with s^3 at most density times its count; 0: none. Its compacted cell's
// first word is then SUB_FLAG | its first sub-cell, and its second l.
#define SUB_MAX_LOG2 4u
#define SUB_FLAG 0x80000000u
uint sub_log2(uvec3 lo, uvec3 hi, uint count, uint sub_min, float density) {
    if (sub_min == 0u || count < sub_min || any(notEqual(hi - lo, uvec3(1u)))) return 0u;
    precise float x = density * float(count);
    uint l = 0u;
    while (l < SUB_MAX_LOG2 && float(1u << (3u * (l + 1u))) <= x) ++l;
    return l;
}
