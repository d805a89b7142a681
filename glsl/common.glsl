// Shared declarations for every gridray compute shader.
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_KHR_shader_subgroup_vote : require
#extension GL_EXT_control_flow_attributes : require

// Largest workgroup the shared-memory arrays below are sized for (the Vulkan minimum limit is 128,
// every device gridray targets allows 1024).
#define MAX_WG 1024
// Enough slots for one value per subgroup at subgroup size 4 and MAX_WG invocations.
#define MAX_SUBGROUPS 256

// Grid description written by the bounds stage and read by every later stage. The host mirror is
// `grid::GridParams` (src/grid/params.rs); keep the two in the same order.
struct GridParams {
    vec4 bmin;      // xyz: scene box minimum; w: insertion pad in cell units
    vec4 bmax;      // xyz: scene box maximum; w: largest coordinate magnitude of the box
    vec4 cell;      // xyz: cell size (0 on a flat axis)
    vec4 inv_cell;  // xyz: cells per unit length (0 on a flat axis)
    uvec4 res;      // xyz: cells per axis; w: total cells
    uvec4 info;     // x: 1 if the cell cap reduced the resolution; y: triangles; z: bounds groups done
    uvec4 bmin_bits; // order-preserving uint encoding of the box minimum, reduced with atomics
    uvec4 bmax_bits;
    uvec4 refs;     // x, y: total references (low, high word); z: largest per-triangle count
    uvec4 span;     // spanning triangles (grid/spanning.comp): x: the list's capacity (0: none);
                    // y: triangles counted as spanning; z: triangles the list holds
};

// The linear id of a workgroup in a 2D dispatch: 1D kernels spread their groups over x and y
// so that inputs larger than maxComputeWorkGroupCount[0] groups still fit.
uint linear_group_id() {
    return gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x;
}

// Position of this invocation in subgroup order. Scans and sorts order their elements by this
// rather than gl_LocalInvocationIndex because the mapping of invocations to subgroups is not
// specified; with full subgroups it is a bijection onto [0, workgroup size).
uint lane_rank() {
    return gl_SubgroupID * gl_SubgroupSize + gl_SubgroupInvocationID;
}

// Monotone map from float to uint so that atomicMin/atomicMax on uints order floats.
uint float_to_ordered(float f) {
    uint u = floatBitsToUint(f);
    return (u & 0x80000000u) != 0u ? ~u : (u | 0x80000000u);
}
float ordered_to_float(uint u) {
    return uintBitsToFloat((u & 0x80000000u) != 0u ? (u & 0x7fffffffu) : ~u);
}


// What the two-level grid adds after the top level's GridParams in its parameter buffer (host
// mirror: `grid::two_level::Level2`).
struct Level2 {
    uvec2 leaf_begin; // device address: first leaf cell of each top cell (u32 per top cell)
    uvec2 leaf_cells; // device address: [start, end) of every leaf cell in the leaf references
    uvec4 totals;     // x, y: leaf cells (low, high word); z, w: leaf references (low, high word)
    vec4 density;     // x: leaf density (target leaf cells per reference of a top cell)
    uvec4 kept;       // x: leaf references that survive the triangle-box test; y: top-level references
                      // of the cells whose fine block would walk in its cell's frame (leaf.glsl)
    uvec2 blocks;     // device address: each top cell's leaf block (two uvec4, see grid/leaf.glsl)
    uvec2 cells;      // device address: the irregular grid's cells (leaf_cells is then each leaf
                      // cell's cell id); zero in the two-level grid
    uvec4 max_dims;   // xyz: the largest leaf block extent per axis (sets the merge rounds)
    uvec2 subs;       // device address: the irregular grid's sub-cell ranges ([begin, end) each)
    uvec2 slot_cells; // device address: the irregular grid's copy of each leaf cell's cell (five
                      // words per leaf cell; zero where traversal reads the cells through the map)
    uvec2 spanning;   // device address: the spanning triangles (g.span.z of them, in index order)
    uvec2 pad;
};

// a / b rounded once to the nearest float, as the CPU mirror's division rounds it. SPIR-V allows a
// device's float division 2.5 ulp of error; one correction step with fused multiply-adds (whose
// residual a - q b is exact) gives the correctly rounded quotient except for quotients within a
// hair of a rounding midpoint (simulated on the CPU with the quotient and the reciprocal each off
// by up to 2 ulp: 25 of 50 million stayed off by one ulp). Infinite or NaN quotients, and
// division by zero or infinity, are returned as the device's division gives them (they are exact
// there).
float div_rn(float a, float b) {
    precise float q = a / b;
    if (isinf(q) || isnan(q) || isinf(b) || b == 0.0 || q == 0.0) return q;
    precise float r = fma(-q, b, a);
    return fma(r, 1.0 / b, q);
}
vec3 div_rn(vec3 a, vec3 b) {
    return vec3(div_rn(a.x, b.x), div_rn(a.y, b.y), div_rn(a.z, b.z));
}
