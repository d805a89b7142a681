// The one-sweep radix sort's state buffer (pc.hist), in 32-bit words, zeroed before each sort:
// - SWEEP_TOTALS + pass * RADIX + d: keys whose digit in `pass` is d (radix_sweep_hist.comp);
// - SWEEP_COUNTERS + pass: the next tile a scatter workgroup of that pass takes;
// - SWEEP_STATUS + (pass & 1) * num_blocks * RADIX + tile * RADIX + d: tile's published count of
//   digit d, flagged in the top two bits: 0 not yet, FLAG_AGGREGATE the tile's own count,
//   FLAG_PREFIX the count of the tile and of every tile before it. Flag and count share one
//   word, so a reader sees both or neither and needs no other ordering.
const uint SWEEP_MAX_PASSES = 4u;
const uint SWEEP_TOTALS = 0u;
const uint SWEEP_COUNTERS = SWEEP_MAX_PASSES * 256u;
const uint SWEEP_STATUS = SWEEP_COUNTERS + SWEEP_MAX_PASSES;
const uint FLAG_AGGREGATE = 1u << 30;
const uint FLAG_PREFIX = 2u << 30;
const uint FLAG_MASK = 3u << 30;
const uint COUNT_MASK = FLAG_AGGREGATE - 1u;
