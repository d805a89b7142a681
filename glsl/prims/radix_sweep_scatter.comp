#version 460
// One-sweep radix sort, part 2: one dispatch per pass (Merrill and Garland's decoupled look-back,
// as in Adinets and Merrill's Onesweep). A workgroup takes the next tile in order from a counter,
// ranks it (radix_rank_tile.glsl), publishes its count of every digit, then finds for each digit
// the count of all earlier tiles by reading back over their published counts until one that
// already includes its own predecessors; it publishes that inclusive count and writes its keys to
// digit base + earlier tiles' count + place in the tile. No histogram or scan dispatch runs between
// passes.
//
// Progress: a tile waits only on tiles taken before it, whose workgroups are running. Where one
// has not published after SPIN_LIMIT reads (a device that runs workgroups one after another, or
// preempts them), the waiting invocation counts that tile's digit itself from the pass's input,
// so every loop here is bounded and no device needs forward progress between workgroups.
#include "common.glsl"
layout(local_size_x_id = 0) in;
layout(constant_id = 6) const uint SPIN_LIMIT = 4096u;
// Predecessor counts a look-back step reads at once.
layout(constant_id = 7) const uint LOOK = 1u;
#include "radix.glsl"
#include "radix_rank.glsl"
#include "wg_scan.glsl"
#include "radix_rank_tile.glsl"
#include "radix_sweep.glsl"
// The state as other workgroups write it: every read goes to memory, none is cached or hoisted.
layout(buffer_reference, std430, buffer_reference_align = 4) coherent volatile buffer Shared32s { uint v[]; };
#define keys_out U32s(pc.keys_out).v
#define vals_out U32s(pc.vals_out).v

shared uint s_tile;
// Keys of each digit in all earlier tiles.
shared uint tile_prefix[RADIX];

// Keys of digit d in tile t of this pass's input, counted directly.
uint count_digit(uint t, uint d) {
    uint size = gl_WorkGroupSize.x * ITEMS;
    uint end = min(t * size + size, pc.n);
    uint c = 0u;
    for (uint i = t * size; i < end; ++i) {
        c += pass_digit(RoU32s(pc.keys_in).v[i]) == d ? 1u : 0u;
    }
    return c;
}

void main() {
    Shared32s st = Shared32s(pc.hist);
    if (gl_LocalInvocationIndex == 0u) {
        s_tile = atomicAdd(st.v[SWEEP_COUNTERS + pc.pass_index], 1u);
    }
    barrier();
    uint tile = s_tile;
    // Surplus groups of a 2D launch's last row take the ids past the last tile.
    if (tile >= pc.num_blocks) return;
    uint wg = gl_WorkGroupSize.x;
    uint nsg = gl_NumSubgroups;
    uint count = rank_tile(tile * wg * ITEMS, RoU32s(pc.keys_in), RoU32s(pc.vals_in));
    uint cur = SWEEP_STATUS + (pc.pass_index & 1u) * pc.num_blocks * RADIX;
    uint next = SWEEP_STATUS + ((pc.pass_index + 1u) & 1u) * pc.num_blocks * RADIX;
    // Publish this tile's own counts first, so later tiles can read past it.
    for (uint d = gl_LocalInvocationIndex; d < RADIX; d += wg) {
        uint own = tile_digit_count(d, count);
        atomicExchange(st.v[cur + tile * RADIX + d], (tile == 0u ? FLAG_PREFIX : FLAG_AGGREGATE) | own);
    }
    scan_digit_totals(RoU32s(pc.hist), SWEEP_TOTALS + pc.pass_index * RADIX);
    for (uint d = gl_LocalInvocationIndex; d < RADIX; d += wg) {
        uint before = 0u;
        // Each step reads the next LOOK predecessors at once (their reads overlap, so a chain of
        // published counts costs one memory latency per LOOK tiles) and takes them nearest first up
        // to one that includes its own predecessors, or one not yet published, which it then waits
        // for. Every step takes at least one tile.
        for (uint j = tile; j > 0u;) {
            uint m = min(LOOK, j);
            uint s[LOOK];
            for (uint k = 0u; k < m; ++k) {
                s[k] = st.v[cur + (j - 1u - k) * RADIX + d];
            }
            uint k = 0u;
            bool done = false;
            for (; k < m && (s[k] & FLAG_MASK) != 0u; ++k) {
                before += s[k] & COUNT_MASK;
                if ((s[k] & FLAG_MASK) == FLAG_PREFIX) {
                    done = true;
                    break;
                }
            }
            if (done) break;
            j -= k;
            if (k == m) continue;
            uint w = s[k];
            for (uint spin = 0u; spin < SPIN_LIMIT && (w & FLAG_MASK) == 0u; ++spin) {
                w = st.v[cur + (j - 1u) * RADIX + d];
            }
            if ((w & FLAG_MASK) == 0u) {
                before += count_digit(j - 1u, d);
            } else {
                before += w & COUNT_MASK;
                if ((w & FLAG_MASK) == FLAG_PREFIX) break;
            }
            --j;
        }
        tile_prefix[d] = before;
        if (tile != 0u) {
            atomicExchange(st.v[cur + tile * RADIX + d], FLAG_PREFIX | (before + tile_digit_count(d, count)));
        }
        // The other parity's status, last read in the pass before this one, is cleared for the next.
        st.v[next + tile * RADIX + d] = 0u;
    }
    barrier();
    for (uint r = 0u; r < ITEMS; ++r) {
        uint pos = r * wg + gl_LocalInvocationIndex;
        if (pos < count) {
            uint k = s_key[pos];
            uint d = pass_digit(k);
            uint dst = digit_base[d] + tile_prefix[d] + (pos - runs[d * nsg]);
            keys_out[dst] = k;
            vals_out[dst] = s_val[pos];
        }
    }
}
