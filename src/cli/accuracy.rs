//! Error of traced hits against the float64 brute-force reference, on a sample of rays.

use crate::scene::Scene;
use crate::traverse::{brute_force_f64, triangle_t_f64, Hit, Ray};
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

#[derive(Clone, Debug, Default, Serialize)]
pub struct Accuracy {
    pub rays: usize,
    /// Reference hits, traced miss.
    pub false_misses: usize,
    /// Reference miss, traced hit.
    pub false_hits: usize,
    /// Both hit, but the traced triangle is not one the reference ties at its closest t.
    pub wrong_ids: usize,
    pub t_rel_err_median: f64,
    pub t_rel_err_p99: f64,
    pub t_rel_err_max: f64,
}

/// Relative tolerance within which two triangles count as tied for the closest hit.
const TIE_REL: f64 = 1e-5;

/// `samples` distinct indices below `n`, scattered over the whole range (an image's rays are in
/// row order, so a plain stride would sample a few columns only).
fn spread_sample(n: usize, samples: usize) -> Vec<usize> {
    let gcd = |mut a: u64, mut b: u64| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    let mut mult = 0x9E37_79B1u64 % n as u64;
    while n > 1 && (mult == 0 || gcd(mult, n as u64) != 1) {
        mult += 1;
    }
    (0..samples.min(n) as u64)
        .map(|k| ((k * mult.max(1)) % n as u64) as usize)
        .collect()
}

/// Compares `hits[i]` with the reference for `rays[i]`, for `samples` evenly spaced rays.
pub fn sample_accuracy(scene: &Scene, rays: &[Ray], hits: &[Hit], samples: usize) -> Accuracy {
    if rays.is_empty() || samples == 0 {
        return Accuracy::default();
    }
    let picks = spread_sample(rays.len(), samples);
    let outcomes: Vec<(u8, Option<f64>)> = picks
        .par_iter()
        .map(|&i| {
            let (r, h) = (&rays[i], &hits[i]);
            match (brute_force_f64(scene, r), h.is_hit()) {
                (None, false) => (0, None),
                (None, true) => (2, None),
                (Some(_), false) => (1, None),
                (Some(rf), true) => {
                    let scale = DVec3::from(r.dir.map(|x| x as f64)).length().max(1e-300);
                    let err =
                        ((h.t as f64 - rf.t).abs() / rf.t.abs().max(1e-12 / scale)).min(f64::MAX);
                    let tied = h.id == rf.id
                        || triangle_t_f64(scene, h.id, r)
                            .map(|t| (t - rf.t).abs() <= TIE_REL * rf.t.abs().max(1e-30))
                            .unwrap_or(false);
                    (if tied { 0 } else { 3 }, Some(err))
                }
            }
        })
        .collect();
    let mut errs: Vec<f64> = outcomes.iter().filter_map(|o| o.1).collect();
    errs.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| {
        if errs.is_empty() {
            0.0
        } else {
            errs[((errs.len() - 1) as f64 * p).round() as usize]
        }
    };
    Accuracy {
        rays: picks.len(),
        false_misses: outcomes.iter().filter(|o| o.0 == 1).count(),
        false_hits: outcomes.iter().filter(|o| o.0 == 2).count(),
        wrong_ids: outcomes.iter().filter(|o| o.0 == 3).count(),
        t_rel_err_median: q(0.5),
        t_rel_err_p99: q(0.99),
        t_rel_err_max: errs.last().copied().unwrap_or(0.0),
    }
}
