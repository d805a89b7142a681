//! The judge: error of traced hits against the float64 brute-force reference on a sample of rays,
//! with the rule that sets aside rays whose answer is ambiguous at float32 precision.

use crate::ray::{Hit, Ray};
use crate::scene::Scene;
use crate::traverse::{all_hits_f64, plane_crossing_f64, RefHit};
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

#[derive(Clone, Debug, Default, Serialize)]
pub struct Accuracy {
    /// Sampled rays with a well-defined answer (the ambiguous ones are left out of every rate).
    pub rays: usize,
    /// Sampled rays whose float64 answer changes under a tiny perturbation of the ray.
    pub ambiguous: usize,
    /// Rays the reference hits.
    pub must_hit: usize,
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

impl Accuracy {
    pub fn false_miss_rate(&self) -> f64 {
        self.false_misses as f64 / self.must_hit.max(1) as f64
    }
    pub fn false_hit_rate(&self) -> f64 {
        self.false_hits as f64 / (self.rays - self.must_hit).max(1) as f64
    }
    pub fn wrong_id_rate(&self) -> f64 {
        self.wrong_ids as f64 / self.must_hit.max(1) as f64
    }
}

/// Relative tolerance within which two triangles count as tied for the closest hit.
const TIE_REL: f64 = 1e-5;

/// `samples` distinct indices below `n`, scattered over the whole range (an image's rays are in
/// row order, so a plain stride would sample a few columns only).
pub fn spread_sample(n: usize, samples: usize) -> Vec<usize> {
    let gcd = |mut a: u64, mut b: u64| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    let mut mult = 0x9E37_79B1u64 % n.max(1) as u64;
    while n > 1 && (mult == 0 || gcd(mult, n as u64) != 1) {
        mult += 1;
    }
    (0..samples.min(n) as u64)
        .map(|k| ((k * mult.max(1)) % n as u64) as usize)
        .collect()
}

/// The float64 answers for a sample of rays, computed once and compared with any number of
/// variants' hits.
///
/// Some rays have no well-defined answer at float precision: a ray aimed at a vertex on a
/// silhouette grazes the surface, and whether it clips a sliver of it is decided by rounding. So
/// each sampled ray whose closest hit is near an edge (or that misses) is also traced with its
/// origin moved by 2^-16 of the scene diagonal in four directions across the ray. A traced answer
/// that is wrong for the ray but right for one of the moved rays counts as ambiguous, not as an
/// error, as does a hit on a triangle the ray meets within float32 precision of its boundary (see
/// `Crossing`) when the reference has nothing clearly nearer. Closest hits that are near an edge at
/// that precision count as near an edge for the moved rays too. A ray through a vertex of a closed mesh hits for every moved ray,
/// so escaping there is still a false miss.
pub struct Reference {
    pub picks: Vec<usize>,
    answers: Vec<Option<RefHit>>,
    moved: Vec<Vec<Option<RefHit>>>,
    /// Print every disagreement counted as an error.
    pub explain: bool,
}

/// The ray's crossing with a triangle's plane in f64, with the slack float32 rounding allows there.
struct Crossing {
    t: f64,
    /// Smallest barycentric coordinate (negative: outside).
    min_bary: f64,
    /// Barycentric slack: 64 float32 ulps of the largest coordinate involved, over the triangle's
    /// height, plus 1e-5; divided by the cosine of the incidence angle, since a grazing crossing is
    /// that much worse conditioned.
    bary_tol: f64,
    /// Relative slack on t, from the same position error along the ray.
    t_tol: f64,
}

fn plane_crossing(scene: &Scene, tri: u32, r: &Ray) -> Option<Crossing> {
    let c = plane_crossing_f64(scene, tri, r)?;
    let cos = c.cos.max(1e-3);
    let pos = 64.0 * f32::EPSILON as f64 * c.magnitude;
    Some(Crossing {
        t: c.t,
        min_bary: c.min_bary,
        bary_tol: (TIE_REL + pos / c.height) / cos,
        t_tol: (TIE_REL + pos / (c.dir_len * c.t.abs()).max(1e-300)) / cos,
    })
}

fn moved_answers(scene: &Scene, r: &Ray, best: Option<RefHit>, delta: f64) -> Vec<Option<RefHit>> {
    if let Some(b) = best {
        if plane_crossing(scene, b.id, r)
            .map(|c| c.min_bary > c.bary_tol.max(1e-3))
            .unwrap_or(false)
        {
            return Vec::new();
        }
    }
    let d = DVec3::from(r.dir.map(|x| x as f64)).normalize();
    let side = if d.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let u = d.cross(side).normalize();
    let v = d.cross(u);
    [u, -u, v, -v]
        .iter()
        .map(|offset| {
            let o = DVec3::from(r.origin.map(|x| x as f64)) + *offset * delta;
            all_hits_f64(
                scene,
                &Ray {
                    origin: o.as_vec3().to_array(),
                    ..*r
                },
            )
            .into_iter()
            .next()
        })
        .collect()
}

/// Whether a traced hit `h` is the answer `a`: the same triangle, or a triangle the ray meets at
/// the same t (within the tie tolerance) on it or within 1e-5 of its edges in barycentric terms (a
/// ray through a shared vertex or edge may rightly report any of the triangles there).
fn matches(scene: &Scene, r: &Ray, h: &Hit, a: &Option<RefHit>) -> bool {
    match a {
        None => !h.is_hit(),
        Some(rf) => {
            h.is_hit()
                && (h.id == rf.id
                    || plane_crossing(scene, h.id, r)
                        .map(|c| {
                            (c.t - rf.t).abs() <= c.t_tol * rf.t.abs().max(1e-30)
                                && c.min_bary >= -c.bary_tol
                        })
                        .unwrap_or(false))
        }
    }
}

impl Reference {
    pub fn new(scene: &Scene, rays: &[Ray], samples: usize) -> Reference {
        Reference::with_picks(scene, rays, spread_sample(rays.len(), samples))
    }

    pub fn with_picks(scene: &Scene, rays: &[Ray], picks: Vec<usize>) -> Reference {
        let (lo, hi) = scene.bounds();
        let delta = (hi - lo).as_dvec3().length() / 65536.0;
        let (answers, moved) = picks
            .par_iter()
            .map(|&i| {
                let best = all_hits_f64(scene, &rays[i]).into_iter().next();
                (best, moved_answers(scene, &rays[i], best, delta))
            })
            .unzip();
        Reference {
            picks,
            answers,
            moved,
            explain: false,
        }
    }

    pub fn evaluate(&self, scene: &Scene, rays: &[Ray], hits: &[Hit]) -> Accuracy {
        self.evaluate_where(scene, rays, hits, |_| true)
    }

    /// As `evaluate`, over the sampled rays whose index passes `keep`.
    pub fn evaluate_where(
        &self,
        scene: &Scene,
        rays: &[Ray],
        hits: &[Hit],
        keep: impl Fn(usize) -> bool + Sync,
    ) -> Accuracy {
        // 0 right, 1 false miss, 2 false hit, 3 wrong triangle, 4 ambiguous; with t error where both hit.
        let outcomes: Vec<(u8, bool, Option<f64>)> = (0..self.picks.len())
            .into_par_iter()
            .filter(|&k| keep(self.picks[k]))
            .map(|k| {
                let i = self.picks[k];
                let (r, h, answer) = (&rays[i], &hits[i], &self.answers[k]);
                let must = answer.is_some();
                if matches(scene, r, h, answer) {
                    let err = answer.map(|rf| {
                        let scale = DVec3::from(r.dir.map(|x| x as f64)).length().max(1e-300);
                        (h.t as f64 - rf.t).abs() / rf.t.abs().max(1e-12 / scale)
                    });
                    return (0, must, err);
                }
                if self.moved[k].iter().any(|m| matches(scene, r, h, m)) {
                    return (4, must, None);
                }
                // A hit on a triangle the ray meets within float32 precision of its boundary, with
                // nothing clearly nearer in the reference, is a graze the reference rounded the other way.
                let grazes = h.is_hit()
                    && plane_crossing(scene, h.id, r)
                        .map(|c| {
                            (c.t - h.t as f64).abs() <= c.t_tol * c.t.abs().max(1e-30)
                                && c.min_bary >= -c.bary_tol
                                && answer.map(|rf| h.t as f64 <= rf.t * (1.0 + c.t_tol)).unwrap_or(true)
                        })
                        .unwrap_or(false);
                if grazes {
                    return (4, must, None);
                }
                let kind = match (answer, h.is_hit()) {
                    (Some(_), false) => 1,
                    (None, true) => 2,
                    _ => 3,
                };
                let err = answer.filter(|_| h.is_hit()).map(|rf| (h.t as f64 - rf.t).abs() / rf.t.abs().max(1e-30));
                if self.explain {
                    let what = ["", "false miss", "false hit", "wrong triangle"][kind as usize];
                    let traced = plane_crossing(scene, h.id.min(scene.indices.len() as u32 - 1), r);
                    let traced = traced.map(|c| format!("t {}, min barycentric {:.3e} (slack {:.1e})", c.t, c.min_bary, c.bary_tol));
                    eprintln!("{what}: ray {i} {r:?}\n  traced {h:?}, its plane: {traced:?}\n  reference {answer:?}, moved {:?}", self.moved[k]);
                }
                (kind, must, err)
            })
            .collect();
        let mut errs: Vec<f64> = outcomes.iter().filter_map(|o| o.2).collect();
        errs.sort_by(|a, b| a.total_cmp(b));
        let q = |p: f64| {
            if errs.is_empty() {
                0.0
            } else {
                errs[((errs.len() - 1) as f64 * p).round() as usize]
            }
        };
        let count = |k: u8| outcomes.iter().filter(|o| o.0 == k).count();
        let ambiguous = count(4);
        Accuracy {
            rays: outcomes.len() - ambiguous,
            ambiguous,
            must_hit: outcomes.iter().filter(|o| o.1 && o.0 != 4).count(),
            false_misses: count(1),
            false_hits: count(2),
            wrong_ids: count(3),
            t_rel_err_median: q(0.5),
            t_rel_err_p99: q(0.99),
            t_rel_err_max: errs.last().copied().unwrap_or(0.0),
        }
    }
}

/// Compares `hits[i]` with the reference for `rays[i]`, for `samples` scattered rays.
pub fn sample_accuracy(scene: &Scene, rays: &[Ray], hits: &[Hit], samples: usize) -> Accuracy {
    if rays.is_empty() || samples == 0 {
        return Accuracy::default();
    }
    Reference::new(scene, rays, samples).evaluate(scene, rays, hits)
}
