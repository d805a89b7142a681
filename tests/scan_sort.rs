//! The GPU prefix sum and radix sort alone against the CPU, at sizes around workgroup and block
//! boundaries, with random and adversarial inputs.

mod common;
use common::*;
use gridray::grid::{sort_bits, SortMethod};
use rand::Rng;

// Around the split sort's tiles (workgroup size) and the ranked and one-sweep sorts' (2,048 keys on
// lavapipe and NVIDIA; 1,024 for ranked sorts from 2^20 keys), and the scan's blocks.
// 1,048,576 is the most elements (1,024 blocks of 1,024) whose block sums the last pass adds up
// itself; one more takes the scan of the block sums.
// 1,025 to 4,096: the one-workgroup scan (at the test workgroup of 256); from 4,097, two
// dispatches.
const SIZES: [usize; 22] = [
    0, 1, 2, 255, 256, 257, 1023, 1024, 1025, 2047, 2048, 2049, 4095, 4096, 4097, 6143, 8193,
    65535, 65537, 100_003, 1_048_576, 1_048_577,
];

fn cpu_scan(v: &[u32]) -> Vec<u32> {
    let mut acc = 0u32;
    v.iter()
        .map(|&x| {
            let o = acc;
            acc = acc.wrapping_add(x);
            o
        })
        .collect()
}

#[test]
fn scan_matches_cpu() {
    let g = gpu();
    // SIZES reach both sides of the one-workgroup scan's bound.
    assert_eq!(g.kernels.scanner.one_group, 4096);
    let mut r = rng(10);
    for &n in &SIZES {
        for pattern in 0..3 {
            let v: Vec<u32> = match pattern {
                0 => (0..n).map(|_| r.gen_range(0..1000)).collect(),
                1 => vec![1; n],
                _ => (0..n).map(|i| (n - i) as u32 % 7).collect(),
            };
            let got = g.kernels.scanner.scan(&g.ctx, &v).unwrap();
            assert_eq!(got, cpu_scan(&v), "scan of {n} elements, pattern {pattern}");
        }
    }
    g.assert_clean();
}

/// Several scans of one length recorded together (each level's dispatches of all of them between
/// the same barriers, as the irregular build's cell scans) equal their CPU scans, at the scan's
/// boundary sizes and past the direct block sums (1,048,577: a level of its own).
#[test]
fn scans_recorded_together_match_cpu() {
    let g = gpu();
    let mut r = rng(11);
    for &n in &[1usize, 257, 1025, 3001, 4096, 4097, 65537, 1_048_577] {
        let a: Vec<u32> = (0..n).map(|_| r.gen_range(0..1000)).collect();
        let b = vec![1u32; n];
        let c: Vec<u32> = (0..n).map(|i| (i % 3 == 0) as u32 * 7).collect();
        let got = g.kernels.scanner.scan_many(&g.ctx, &[&a, &b, &c]).unwrap();
        for (k, v) in [&a, &b, &c].iter().enumerate() {
            assert_eq!(got[k], cpu_scan(v), "scan {k} of {n} elements");
        }
    }
    assert!(g
        .kernels
        .scanner
        .scan_many(&g.ctx, &[&[1, 2], &[3]])
        .is_err());
    g.assert_clean();
}

fn check_sort(g: &Gpu, keys: &[u32], bits: u32, what: &str) {
    check_sort_with(g, &g.kernels.sorter, keys, bits, what);
}

fn check_sort_with(g: &Gpu, sorter: &gridray::grid::Sorter, keys: &[u32], bits: u32, what: &str) {
    let vals: Vec<u32> = (0..keys.len() as u32).collect();
    let (k, v) = sorter
        .sort(&g.ctx, &g.kernels.scanner, keys, &vals, bits)
        .unwrap();
    let mut want: Vec<(u32, u32)> = keys.iter().copied().zip(vals.iter().copied()).collect();
    want.sort_by_key(|p| p.0); // stable
    let (wk, wv): (Vec<u32>, Vec<u32>) = want.into_iter().unzip();
    assert_eq!(k, wk, "{what}: keys");
    assert_eq!(v, wv, "{what}: values (stability)");
}

#[test]
fn sort_matches_cpu() {
    let g = gpu();
    let mut r = rng(11);
    for &n in &SIZES {
        let cells: u64 = (n as u64 * 5).max(2);
        let bits = sort_bits(cells);
        let random: Vec<u32> = (0..n).map(|_| r.gen_range(0..cells) as u32).collect();
        check_sort(&g, &random, bits, &format!("{n} random keys"));
        check_sort(
            &g,
            &vec![3u32.min(cells as u32 - 1); n],
            bits,
            &format!("{n} equal keys"),
        );
        let desc: Vec<u32> = (0..n)
            .map(|i| ((n - 1 - i) as u64 % cells) as u32)
            .collect();
        check_sort(&g, &desc, bits, &format!("{n} descending keys"));
    }
    g.assert_clean();
}

#[test]
fn sort_bit_counts() {
    assert_eq!(sort_bits(0), 0);
    assert_eq!(sort_bits(1), 0);
    assert_eq!(sort_bits(2), 1);
    assert_eq!(sort_bits(16), 4);
    assert_eq!(sort_bits(17), 5);
    assert_eq!(sort_bits(1 << 26), 26);
    let g = gpu();
    // Odd pass counts end in the alternate buffers; every width from 1 to 32 bits.
    let mut r = rng(12);
    for bits in [1u32, 3, 4, 5, 8, 13, 17, 32] {
        let mask = if bits == 32 {
            u32::MAX
        } else {
            (1u32 << bits) - 1
        };
        let keys: Vec<u32> = (0..3000).map(|_| r.gen::<u32>() & mask).collect();
        check_sort(&g, &keys, bits, &format!("{bits}-bit keys"));
    }
    g.assert_clean();
}

/// More tiles than one dispatch row holds (maxComputeWorkGroupCount[0], 65,535 on lavapipe and
/// NVIDIA): the launch becomes 2D and its last row has surplus groups, which must neither write
/// histogram entries of the next digit nor scatter keys. With 64-invocation kernels that happens
/// from 4.2M keys (sort) and 16.8M elements (scan, 4 per invocation).
#[test]
fn sort_and_scan_past_one_dispatch_row() {
    let g = gpu();
    let max_x = g.ctx.info.max_workgroup_count[0] as usize;
    // Past one row of 64-invocation groups means over max_x * 64 keys: 4.2M on lavapipe, but
    // 137 billion on devices with 2^31 - 1 groups per row, more than any host holds.
    if max_x > 1 << 20 {
        eprintln!(
            "skipped: {max_x} workgroups per dispatch row; the inputs would not fit in memory"
        );
        return;
    }
    let sorter = gridray::grid::Sorter::with_digit_bits(&g.ctx, 64, 4).unwrap();
    let scanner = gridray::grid::Scanner::new(&g.ctx, 64).unwrap();
    let mut r = rng(12);
    let n = max_x * 64 + 70_001;
    let cells = 3_000_000u32;
    let keys: Vec<u32> = (0..n).map(|_| r.gen_range(0..cells)).collect();
    let vals: Vec<u32> = (0..n as u32).collect();
    let (k, v) = sorter
        .sort(&g.ctx, &scanner, &keys, &vals, sort_bits(cells as u64))
        .unwrap();
    let mut want: Vec<(u32, u32)> = keys.iter().copied().zip(vals.iter().copied()).collect();
    want.sort_by_key(|p| p.0);
    assert!(
        k.iter().zip(&want).all(|(a, b)| *a == b.0),
        "{n} keys sorted"
    );
    assert!(
        v.iter().zip(&want).all(|(a, b)| *a == b.1),
        "{n} values in stable order"
    );
    let n = max_x * 64 * 4 + 5_000;
    let ones = vec![1u32; n];
    let got = scanner.scan(&g.ctx, &ones).unwrap();
    assert!(
        got.iter().enumerate().all(|(i, &x)| x == i as u32),
        "scan of {n} ones"
    );
    g.assert_clean();
}

/// Every sort method sorts alike (stable, every key width): the split sort with both digit widths
/// at 64 and 256 invocations, and the ranked, one-sweep and hybrid sorts (which size their own
/// workgroups).
#[test]
fn every_sort_method() {
    let g = gpu();
    let mut r = rng(13);
    assert_eq!(g.kernels.sorter.method, SortMethod::Hybrid, "the default");
    for wg in [64, 256] {
        for method in [
            SortMethod::Split { digit_bits: 4 },
            SortMethod::Split { digit_bits: 8 },
            SortMethod::Ranked,
            SortMethod::Onesweep,
            // One sweep for 1,000 and 100,003 keys, ranked for 300,000 (past 128 tiles of 2,048).
            SortMethod::Hybrid,
        ] {
            let sorter = gridray::grid::Sorter::with_method(&g.ctx, wg, method).unwrap();
            assert_eq!(sorter.method, method);
            for (n, cells) in [
                (1000usize, 3u64),
                (100_003, 1 << 20),
                (300_000, (1 << 31) + 5),
            ] {
                let keys: Vec<u32> = (0..n).map(|_| r.gen_range(0..cells) as u32).collect();
                let vals: Vec<u32> = (0..n as u32).collect();
                let (k, v) = sorter
                    .sort(&g.ctx, &g.kernels.scanner, &keys, &vals, sort_bits(cells))
                    .unwrap();
                let mut want: Vec<(u32, u32)> = keys.into_iter().zip(vals).collect();
                want.sort_by_key(|p| p.0);
                let (wk, wv): (Vec<u32>, Vec<u32>) = want.into_iter().unzip();
                assert_eq!(
                    (k, v),
                    (wk, wv),
                    "{n} keys below {cells}, {method:?}, workgroup {wg}"
                );
            }
        }
    }
    // The ranked sort scans its histogram per digit column up to five subgroup steps of tiles
    // (300,000 keys above take several steps) and keeps the whole-histogram scan past that:
    // 1.1M keys are over 500 tiles, and past 2^20 keys, of the large sorts' tiles.
    let n = 1_100_000usize;
    let keys: Vec<u32> = (0..n).map(|_| r.gen_range(0..1u32 << 22)).collect();
    let vals: Vec<u32> = (0..n as u32).collect();
    let (k, v) = g
        .kernels
        .sorter
        .sort(&g.ctx, &g.kernels.scanner, &keys, &vals, 22)
        .unwrap();
    let mut want: Vec<(u32, u32)> = keys.into_iter().zip(vals).collect();
    want.sort_by_key(|p| p.0);
    let (wk, wv): (Vec<u32>, Vec<u32>) = want.into_iter().unzip();
    assert!(k == wk && v == wv, "ranked sort of {n} keys");
    assert!(
        n as u32 / g.kernels.sorter.tile() > 5 * 4 * 8,
        "tiles past the column scan's limit"
    );
    // The large sorts' tiles (1,024 keys; GPUs take them from 2^20 keys, CPU devices never), here
    // from 100,000 keys: across their boundaries and past the column scan's limit.
    for method in [SortMethod::Ranked, SortMethod::Hybrid] {
        let large =
            gridray::grid::Sorter::with_tile_bounds(&g.ctx, 256, method, 100_000, 0).unwrap();
        let t = large.ranked_tile_of(100_000) as usize;
        assert!(
            t < large.tile() as usize,
            "{method:?}: large tiles are smaller"
        );
        for n in [100_000, 100_000 + t - 1, 300_000 + 1, 1_100_000] {
            let keys: Vec<u32> = (0..n).map(|_| r.gen_range(0..1u32 << 21)).collect();
            check_sort_with(
                &g,
                &large,
                &keys,
                21,
                &format!("{method:?}, large tiles: {n} keys"),
            );
        }
    }
    // The small one-sweep tiles (512 keys; GPUs take them up to 128 of them, CPU devices
    // never), here up to 10,000 keys: across their tile boundaries, at the bound and past it
    // (the normal tiles again), on keys sharing a digit and at the widths of one to three passes.
    for method in [SortMethod::Onesweep, SortMethod::Hybrid] {
        let small =
            gridray::grid::Sorter::with_tile_bounds(&g.ctx, 256, method, u32::MAX, 10_000).unwrap();
        let t = small.small_tile().expect("a small tile") as usize;
        assert!(
            t < small.tile() as usize,
            "{method:?}: small tiles are smaller"
        );
        for n in [2, t - 1, t, t + 1, 3 * t + 5, 9_999, 10_000, 10_001, 20_000] {
            for bits in [5, 13, 21] {
                let keys: Vec<u32> = (0..n).map(|_| r.gen_range(0..1u32 << bits)).collect();
                let what = format!("{method:?}, small tiles: {n} {bits}-bit keys");
                check_sort_with(&g, &small, &keys, bits, &what);
            }
            let same = vec![77u32; n];
            let what = format!("{method:?}, small tiles: {n} equal keys");
            check_sort_with(&g, &small, &same, 21, &what);
        }
    }
    assert!(gridray::grid::Sorter::with_digit_bits(&g.ctx, 256, 5).is_err());
    g.assert_clean();
}

/// The one-sweep sort against the CPU's stable sort at its tile boundaries, at every key width,
/// on keys that all share a digit and on keys past the sorted bits (the rebuilds' ~0 slots): with
/// this device's wait before a tile counts a late predecessor itself, and with no wait at all, so
/// that every tile counts every predecessor's digits itself and that path is checked alone.
#[test]
fn onesweep_sort() {
    let g = gpu();
    let mut r = rng(17);
    let waiting = gridray::grid::Sorter::with_method(&g.ctx, 256, SortMethod::Onesweep).unwrap();
    let counting = gridray::grid::Sorter::onesweep_with_spin_limit(&g.ctx, 0).unwrap();
    assert_eq!(waiting.method, SortMethod::Onesweep);
    let t = waiting.tile() as usize;
    for (sorter, name) in [(&waiting, "waiting"), (&counting, "counting")] {
        for n in [2, t - 1, t, t + 1, 3 * t - 1, 5 * t + 7] {
            let keys: Vec<u32> = (0..n).map(|_| r.gen_range(0..1u32 << 21)).collect();
            check_sort_with(&g, sorter, &keys, 21, &format!("{name}: {n} keys"));
            let same = vec![77u32; n];
            check_sort_with(&g, sorter, &same, 21, &format!("{name}: {n} equal keys"));
        }
        for bits in 1..=32u32 {
            let n = 2 * t + 3;
            let keys: Vec<u32> = (0..n)
                .map(|_| (r.gen::<u64>() & ((1u64 << bits) - 1)) as u32)
                .collect();
            check_sort_with(&g, sorter, &keys, bits, &format!("{name}: {bits}-bit keys"));
        }
        // Keys of ~0 (past any cell) among 20-bit keys sort by their low 20 bits, after all others.
        let keys: Vec<u32> = (0..4 * t)
            .map(|i| {
                if i % 5 == 0 {
                    u32::MAX
                } else {
                    r.gen_range(0..1u32 << 20)
                }
            })
            .collect();
        let vals: Vec<u32> = (0..keys.len() as u32).collect();
        let (k, v) = sorter
            .sort(&g.ctx, &g.kernels.scanner, &keys, &vals, 20)
            .unwrap();
        let mut want: Vec<(u32, u32)> = keys.iter().copied().zip(vals).collect();
        want.sort_by_key(|p| p.0 & ((1 << 20) - 1));
        let (wk, wv): (Vec<u32>, Vec<u32>) = want.into_iter().unzip();
        assert!(k == wk && v == wv, "{name}: keys past the sorted bits");
    }
    // Many tiles in flight at once: half a million keys.
    let keys: Vec<u32> = (0..500_000).map(|_| r.gen_range(0..1u32 << 22)).collect();
    check_sort_with(&g, &waiting, &keys, 22, "waiting: 500,000 keys");
    g.assert_clean();
}

/// The kept pairs moved ahead of the sort (the leaf and sub-grid levels' compaction) equal the CPU's
/// filter, in order, at sizes around its tiles (eight workgroups: 2,048 slots at 256 invocations)
/// and the scan's blocks, with none, all, every other and random pairs dropped; output slots past
/// the kept pairs (a rebuild's earlier, larger count) get the key and value ~0.
#[test]
fn pair_compaction_matches_cpu() {
    let g = gpu();
    let mut r = rng(12);
    let tile = g.kernels.workgroup as usize * 8;
    for &n in &[
        0usize,
        1,
        2,
        255,
        257,
        tile - 1,
        tile,
        tile + 1,
        3 * tile + 5,
        100_003,
    ] {
        for pattern in 0..4 {
            let keys: Vec<u32> = (0..n)
                .map(|i| {
                    let drop = match pattern {
                        0 => false,
                        1 => true,
                        2 => i % 2 == 1,
                        _ => r.gen_bool(0.6),
                    };
                    if drop {
                        u32::MAX
                    } else {
                        r.gen_range(0..1_000_000)
                    }
                })
                .collect();
            let vals: Vec<u32> = (0..n as u32).collect();
            let want: Vec<(u32, u32)> = keys
                .iter()
                .zip(&vals)
                .filter(|(k, _)| **k != u32::MAX)
                .map(|(k, v)| (*k, *v))
                .collect();
            for extra in [0u32, 3] {
                let cap = want.len() as u32 + extra;
                let (k, v) = g
                    .kernels
                    .compact_pairs
                    .compact(&g.ctx, &g.kernels.scanner, &keys, &vals, cap)
                    .unwrap();
                let mut expect = want.clone();
                expect.extend((0..extra).map(|_| (u32::MAX, u32::MAX)));
                let got: Vec<(u32, u32)> = k.into_iter().zip(v).collect();
                assert_eq!(
                    got, expect,
                    "{n} pairs, pattern {pattern}, {extra} spare slots"
                );
            }
        }
    }
    g.assert_clean();
}
