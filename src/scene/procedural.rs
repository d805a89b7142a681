//! Procedural scenes of a stated family and size, for scaling runs and tests.

use super::Scene;
use glam::Vec3;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Family {
    /// A tessellated sphere (latitude-longitude), evenly spread triangles on a closed surface.
    Sphere,
    /// A height-field terrain: a flat-ish grid of triangles with a sine landscape.
    Terrain,
    /// Uniformly random small triangles filling a cube.
    Soup,
    /// A dense small sphere in a large box made of a few huge triangles (the teapot in a stadium).
    Stadium,
}

/// A scene of about `n` triangles (at least 2) from `family`.
pub fn generate(family: Family, n: usize) -> Scene {
    let n = n.max(2);
    let mut s = Scene {
        name: format!("{family:?}-{n}").to_lowercase(),
        ..Default::default()
    };
    match family {
        Family::Sphere => sphere(&mut s, Vec3::ZERO, 1.0, n),
        Family::Terrain => {
            let k = ((n as f64 / 2.0).sqrt().ceil() as usize).max(1);
            for j in 0..=k {
                for i in 0..=k {
                    let (x, z) = (i as f32 / k as f32, j as f32 / k as f32);
                    let y = 0.08 * ((x * 17.0).sin() * (z * 13.0).cos())
                        + 0.03 * ((x * 71.0 + z * 53.0).sin());
                    s.positions.push([x, y, z]);
                }
            }
            let at = |i: usize, j: usize| (j * (k + 1) + i) as u32;
            for j in 0..k {
                for i in 0..k {
                    s.indices.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                    s.indices.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
                }
            }
        }
        Family::Soup => {
            let mut r = crate::traverse::raygen::rng(0x2545_F491_4F6C_DD1D);
            let mut next = move || rand::Rng::gen::<f32>(&mut r);
            let size = 2.0 / (n as f32).cbrt();
            for t in 0..n {
                let c = Vec3::new(next(), next(), next());
                for _ in 0..3 {
                    let p = c + (Vec3::new(next(), next(), next()) - 0.5) * size;
                    s.positions.push(p.to_array());
                }
                let b = 3 * t as u32;
                s.indices.push([b, b + 1, b + 2]);
            }
        }
        Family::Stadium => {
            sphere(&mut s, Vec3::ZERO, 0.01, n.saturating_sub(12).max(2));
            box_walls(&mut s, 100.0);
            // Look at the small sphere from inside the stadium.
            s.camera = Some(crate::scene::Camera {
                eye: Vec3::new(0.0, 0.0, 0.05),
                target: Vec3::ZERO,
                up: Vec3::Y,
                fov_y_deg: 30.0,
            });
        }
    }
    s
}

/// The 12 triangles of the box [-e, e]^3's faces (the stadium's walls), added to `s`.
pub fn box_walls(s: &mut Scene, e: f32) {
    let base = s.positions.len() as u32;
    for z in [-e, e] {
        for y in [-e, e] {
            for x in [-e, e] {
                s.positions.push([x, y, z]);
            }
        }
    }
    for f in [
        [0, 1, 3, 2],
        [4, 6, 7, 5],
        [0, 4, 5, 1],
        [2, 3, 7, 6],
        [0, 2, 6, 4],
        [1, 5, 7, 3],
    ] {
        s.indices.push([base + f[0], base + f[1], base + f[2]]);
        s.indices.push([base + f[0], base + f[2], base + f[3]]);
    }
}

fn sphere(s: &mut Scene, c: Vec3, r: f32, n: usize) {
    // stacks * slices * 2 - 2 * slices ~ n with slices = 2 * stacks.
    let stacks = ((n as f64 / 4.0).sqrt().ceil() as u32).max(2);
    let slices = 2 * stacks;
    let base = s.positions.len() as u32;
    for i in 0..=stacks {
        let phi = std::f32::consts::PI * i as f32 / stacks as f32;
        for j in 0..slices {
            let th = std::f32::consts::TAU * j as f32 / slices as f32;
            s.positions.push(
                (c + r * Vec3::new(phi.sin() * th.cos(), phi.cos(), phi.sin() * th.sin()))
                    .to_array(),
            );
        }
    }
    let at = |i: u32, j: u32| base + i * slices + (j % slices);
    for i in 0..stacks {
        for j in 0..slices {
            if i > 0 {
                s.indices.push([at(i, j), at(i, j + 1), at(i + 1, j + 1)]);
            }
            if i + 1 < stacks {
                s.indices.push([at(i, j), at(i + 1, j + 1), at(i + 1, j)]);
            }
        }
    }
}

/// A count such as 1000, 10k or 2.5M: positive, whole, and at most `max`.
pub fn parse_count(s: &str, max: usize) -> anyhow::Result<usize> {
    let t = s.trim().to_lowercase();
    let (num, mult) = match t.chars().last() {
        Some('k') => (&t[..t.len() - 1], 1e3),
        Some('m') => (&t[..t.len() - 1], 1e6),
        _ => (&t[..], 1.0),
    };
    let v: f64 = num
        .parse()
        .map_err(|_| anyhow::anyhow!("'{s}' is not a count like 1000, 10k or 2.5M"))?;
    let n = v * mult;
    if n.is_nan() || n < 1.0 {
        anyhow::bail!("'{s}': a count must be at least 1");
    }
    if n > max as f64 {
        anyhow::bail!("'{s}': at most {max} is allowed here");
    }
    Ok(n as usize)
}

/// A procedural scene named on the command line as `FAMILY:COUNT` (`stadium:100k`, `sphere:1M`),
/// or `None` if `spec` does not have that form.
pub fn from_spec(spec: &str) -> Option<anyhow::Result<Scene>> {
    use clap::ValueEnum;
    let (family, count) = spec.split_once(':')?;
    let family = Family::from_str(family, true).ok()?;
    Some(parse_count(count, 200_000_000).map(|n| generate(family, n)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn procedural_specs() {
        let s = from_spec("stadium:2k").expect("a spec").unwrap();
        assert!(
            s.triangle_count() >= 1500 && s.triangle_count() <= 2500,
            "{}",
            s.triangle_count()
        );
        assert!(from_spec("Sphere:1k").is_some());
        assert!(from_spec("teapot.obj").is_none());
        assert!(from_spec("nothing:10").is_none());
        assert!(from_spec("soup:0").expect("a spec").is_err());
    }
}
