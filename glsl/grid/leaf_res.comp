#version 460
// Two-level stage 2: each top cell's two candidate leaf blocks (grid/leaf.glsl): the fine one from
// its reference count and the extent of its content, and the coarse one of the cube rule over the
// whole cell. The leaf-choice stage keeps one of them.
//
// Each block is a 16-step bisection (leaf_block), a chain of dependent tests that one invocation
// takes in turn: with few top cells the whole stage is that chain's latency. With `lanes` > 1 a
// group of that many lanes of a subgroup takes a cell, half of them per search: each half tests
// the mids of the next `depth` steps at once (every node of the bisection's tree below the current
// range, 2^depth - 1 of them) and then follows the outcomes down the tree, so a search is
// 16 / depth rounds of one test. The steps, and so the blocks, are the one-lane search's.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_KHR_shader_subgroup_shuffle : require
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "leaf.glsl"
layout(std430, binding = 0) buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec2 top_ranges;
    uvec2 lo;
    uvec2 hi;
    uvec2 blocks;
    uvec2 alt;
    uint cells;
    uint lanes;  // 1, or a power of two up to the subgroup size (the kernel needs full subgroups)
} pc;
#define top_ranges RoU32s(pc.top_ranges).v
// 0: the pipeline for one lane per top cell, built without the lane-group path.
layout(constant_id = 2) const uint GROUPS = 1;

// The bisection of leaf_block by the `width` lanes of a subgroup from lane `first`, this one being
// `j` of them: lane j tests node j + 1 of the tree in heap order (node k's children are 2k, where
// the test failed, and 2k + 1), replaying its path from the round's range to find its mid.
uint group_search(GridParams g, uint t, vec3 umin, vec3 umax, uint width, uint first, uint j) {
    uint depth = uint(max(findMSB(width), 1));
    uint node = j + 1u;
    uint level = uint(findMSB(node));
    uint lo = 1u, hi = MAX_LEAF_RES;
    for (uint done = 0u; done < LEAF_STEPS; done += depth) {
        uint steps = min(depth, LEAF_STEPS - done);
        uint a = lo, b = hi;
        for (uint i = 0u; i < depth; ++i) {
            if (i < level) bisect_step(((node >> (level - 1u - i)) & 1u) != 0u, a, b);
        }
        bool fits = node < (1u << steps) && res_fits(g, bisect_mid(a, b), umin, umax, t);
        uvec4 votes = subgroupBallot(fits);
        uint k = 1u;
        for (uint s = 0u; s < steps; ++s) {
            bool up = subgroupBallotBitExtract(votes, first + k - 1u);
            bisect_step(up, lo, hi);
            k = 2u * k + (up ? 1u : 0u);
        }
    }
    return lo;
}

void store_blocks(uint c, uint refs, LeafBlock fine, LeafBlock coarse) {
    store_block(pc.blocks, c, fine);
    // The references of levels that would walk in their cell's frame (see cell_frames_on).
    if (refs > 0u && leaf_cell_frame(g, fine.res)) atomicAdd(l2.kept.y, refs);
    store_block(pc.alt, c, coarse);
}

void main() {
    if (GROUPS == 0u || pc.lanes <= 1u) {
        uint c = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
        if (c >= pc.cells) return;
        uint refs = top_ranges[2u * c + 1u] - top_ranges[2u * c];
        vec3 umin = vec3(0.0), umax = vec3(0.0);
        if (refs > 0u) load_extent(pc.lo, pc.hi, c, umin, umax);
        store_blocks(c, refs, leaf_block(g, refs, l2.density.x, umin, umax),
                     coarse_block(g, refs, l2.density.x, umin, umax));
        return;
    }
    // Lanes in subgroup order (full subgroups), `lanes` consecutive ones per cell.
    uint c = (linear_group_id() * gl_WorkGroupSize.x + lane_rank()) / pc.lanes;
    if (c >= pc.cells) return;
    uint refs = top_ranges[2u * c + 1u] - top_ranges[2u * c];
    vec3 umin = vec3(0.0), umax = vec3(0.0);
    if (refs > 0u) load_extent(pc.lo, pc.hi, c, umin, umax);
    uint width = pc.lanes / 2u;
    uint j = gl_SubgroupInvocationID % pc.lanes;
    bool coarse = j >= width;
    j %= width;
    uint R = 0u;
    if (refs > 0u) {
        // The coarse search runs over the whole cell; its block is then taken over the content.
        vec3 smin = coarse ? vec3(0.0) : umin, smax = coarse ? vec3(1.0) : umax;
        uint t = leaf_target(refs, l2.density.x);
        R = group_search(g, t, smin, smax, width, gl_SubgroupInvocationID - j, j);
    }
    // Each half's first lane hands its resolution to the cell's first lane, which stores both.
    uint other = subgroupShuffle(R, min(gl_SubgroupInvocationID + width, gl_SubgroupSize - 1u));
    if (!coarse && j == 0u) store_blocks(c, refs, block_at(g, R, umin, umax), block_at(g, other, umin, umax));
}
