// The tiles over which a pairs pass counts its kept pairs and grid/compact_pairs.comp moves them:
// PAIR_TILE_ROUNDS workgroups' worth of slots (the host's `TILE_ROUNDS`; the pairs passes and the
// compaction are built with one workgroup size).
#define PAIR_TILE_ROUNDS 8u
uint pair_tile() {
    return gl_WorkGroupSize.x * PAIR_TILE_ROUNDS;
}
