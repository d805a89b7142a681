//! The path tracer (lavapipe, under validation): furnace tests with exact answers, next-event
//! estimation against pure path tracing on the Cornell box, smooth normals on a coarse sphere,
//! buffers only for what a scene has, the same bits for the same seed, and the Cornell box's
//! glowing light and non-black boxes checked numerically.

mod common;
use common::{icosphere, merge, output_text, run_gridray};
use glam::Vec3;
use gridray::backend::gpu_grid::GpuGridBackend;
use gridray::backend::{BackendOptions, Gpu};
use gridray::render::path::{render_path, Environment, PathOptions, RenderedImage, ShadeMode};
use gridray::scene::{Camera, Material, Scene};
use gridray::vk::ContextOptions;
use std::sync::{Mutex, OnceLock};

static GPU: OnceLock<Mutex<Gpu>> = OnceLock::new();

fn render(scene: &Scene, camera: &Camera, opts: &PathOptions) -> RenderedImage {
    let gpu = GPU
        .get_or_init(|| {
            let mut o = ContextOptions::from_env();
            o.validate = std::env::var("GRIDRAY_VALIDATE")
                .map(|v| v != "0")
                .unwrap_or(true);
            Mutex::new(Gpu::open(&o, 256).expect("no usable Vulkan device"))
        })
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let mut b = GpuGridBackend::new(&gpu, scene, &BackendOptions::default()).unwrap();
    let img = render_path(&gpu.ctx, &mut b, scene, camera, opts, |_| {}).unwrap();
    let msgs = gpu.ctx.validation_messages();
    assert!(msgs.is_empty(), "validation: {msgs:?}");
    img
}

/// Every triangle of `s` gets one diffuse material of albedo `a`.
fn with_albedo(mut s: Scene, a: f32) -> Scene {
    s.materials = vec![Material::diffuse([a; 3])];
    s.material = vec![0; s.triangle_count()];
    s
}

fn camera(eye: [f32; 3], target: [f32; 3]) -> Camera {
    Camera {
        eye: Vec3::from(eye),
        target: Vec3::from(target),
        up: Vec3::Y,
        fov_y_deg: 40.0,
    }
}

fn furnace(spp: u32, bounces: u32) -> PathOptions {
    PathOptions {
        width: 32,
        height: 32,
        spp,
        bounces,
        environment: Environment::uniform(1.0),
        ..Default::default()
    }
}

fn mean(v: impl Iterator<Item = f32>) -> (f64, f64, usize) {
    let v: Vec<f64> = v.map(|x| x as f64).collect();
    let n = v.len();
    let m = v.iter().sum::<f64>() / n as f64;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n.max(2) - 1) as f64;
    (m, var, n)
}

/// A closed albedo-1 diffuse sphere under a uniform sky of radiance 1 is invisible: every path
/// that leaves it carries throughput 1 to the sky, so every pixel is 1 (to float rounding: a
/// convex object sends every scattered ray straight to the sky, so there is no Monte Carlo error).
/// With a second closed object beside it, light bounces between them and Russian roulette adds
/// variance: the mean over the image is 1 within 4 standard errors.
/// Image sizes that are not whole workgroups check that the camera pass queues every pixel once.
#[test]
fn white_furnace_object_is_invisible() {
    let s = with_albedo(icosphere([0.0, 0.0, 0.0], 1.0, 3), 1.0);
    for (w, h, spp) in [(32, 32, 4), (13, 7, 1), (5, 37, 1)] {
        let opts = PathOptions {
            width: w,
            height: h,
            ..furnace(spp, 8)
        };
        let img = render(&s, &camera([0.0, 0.3, 4.0], [0.0; 3]), &opts);
        assert_eq!(img.rgb.len(), (w * h) as usize);
        for (i, p) in img.rgb.iter().enumerate() {
            for c in p {
                assert!((c - 1.0).abs() < 1e-3, "{w}x{h} pixel {i}: {p:?}");
            }
        }
    }
    let mut two = icosphere([-1.1, 0.0, 0.0], 1.0, 3);
    merge(&mut two, &icosphere([1.1, 0.0, 0.0], 1.0, 3));
    let two = with_albedo(two, 1.0);
    let img = render(&two, &camera([0.0, 0.5, 6.0], [0.0; 3]), &furnace(16, 64));
    let (m, var, n) = mean(img.rgb.iter().map(|p| p[1]));
    let se = (var / n as f64).sqrt();
    assert!(
        (m - 1.0).abs() <= 4.0 * se + 1e-4,
        "mean {m} (standard error {se})"
    );
}

/// A convex albedo-0.5 object with one bounce reflects exactly half the uniform sky.
#[test]
fn half_albedo_one_bounce_is_half_the_sky() {
    let s = with_albedo(icosphere([0.0, 0.0, 0.0], 1.0, 3), 0.5);
    let img = render(&s, &camera([0.0, 0.0, 3.0], [0.0; 3]), &furnace(2, 1));
    let w = img.width as usize;
    // The centre pixel sees the sphere; the corner sees the sky.
    let centre = img.rgb[(img.height as usize / 2) * w + w / 2];
    let corner = img.rgb[0];
    assert!(centre.iter().all(|c| (c - 0.5).abs() < 1e-3), "{centre:?}");
    assert!(corner.iter().all(|c| (c - 1.0).abs() < 1e-6), "{corner:?}");
    let on: Vec<_> = img.rgb.iter().filter(|p| p[0] < 0.75).collect();
    assert!(on.len() > 100, "the sphere covers pixels");
    assert!(
        on.iter().all(|p| (p[0] - 0.5).abs() < 1e-3),
        "every sphere pixel is 0.5"
    );
}

fn cornell() -> Scene {
    gridray::scene::load(Some("scenes/cornell_box/CornellBox-Original.obj")).unwrap()
}

fn cornell_camera() -> Camera {
    camera([0.0, 1.0, 3.9], [0.0, 1.0, 0.0])
}

/// Light sampling with MIS and pure path tracing estimate the same image of the Cornell box:
/// over several seeds, the image means (and those of its four quadrants) agree within 4 standard
/// errors of their difference.
#[test]
fn next_event_estimation_agrees_with_path_tracing() {
    let s = cornell();
    let seeds = 6;
    let runs = |nee: bool| -> Vec<[f64; 5]> {
        (0..seeds)
            .map(|k| {
                let o = PathOptions {
                    width: 24,
                    height: 24,
                    spp: 16,
                    bounces: 4,
                    seed: 100 + k,
                    nee,
                    ..Default::default()
                };
                let img = render(&s, &cornell_camera(), &o);
                let lum = |p: &[f32; 3]| (p[0] + p[1] + p[2]) as f64 / 3.0;
                let mut out = [0.0; 5];
                for (i, p) in img.rgb.iter().enumerate() {
                    let (x, y) = (i % 24, i / 24);
                    out[0] += lum(p) / 576.0;
                    out[1 + (x / 12) + 2 * (y / 12)] += lum(p) / 144.0;
                }
                out
            })
            .collect()
    };
    let (a, b) = (runs(true), runs(false));
    for r in 0..5 {
        let ma = mean(a.iter().map(|v| v[r] as f32));
        let mb = mean(b.iter().map(|v| v[r] as f32));
        let se = (ma.1 / seeds as f64 + mb.1 / seeds as f64).sqrt();
        assert!(
            (ma.0 - mb.0).abs() <= 4.0 * se + 1e-3,
            "region {r}: NEE {} against path tracing {} (standard error {se})",
            ma.0,
            mb.0
        );
        // Light sampling is the better estimator: less spread between seeds.
        if r == 0 {
            assert!(ma.1 < mb.1, "NEE variance {} against {}", ma.1, mb.1);
        }
    }
}

/// Shading normals interpolated over a coarse sphere (80 faces) follow the sphere: the normal
/// shown in `normals` mode is within 1.5 degrees of the analytic normal (the direction of the hit
/// point from the centre), where the faces' own normals are off by more than 5 degrees.
#[test]
fn smooth_normals_match_the_sphere() {
    let s = icosphere([0.0, 0.0, 0.0], 1.0, 1);
    let cam = camera([0.0, 0.0, 3.0], [0.0; 3]);
    // 16 jittered samples per pixel average to the normal at the pixel's centre.
    let o = PathOptions {
        width: 48,
        height: 48,
        spp: 16,
        mode: ShadeMode::Normals,
        ..Default::default()
    };
    let img = render(&s, &cam, &o);
    assert!(img.report.buffers.iter().any(|b| b.0 == "corner normals"));
    let basis = cam.basis(48, 48);
    let (mut worst, mut worst_flat, mut checked) = (0.0f32, 0.0f32, 0);
    for y in 0..48 {
        for x in 0..48 {
            let r = basis.ray(x, y);
            let Some(hit) = gridray::traverse::brute_force_f64(&s, &r) else {
                continue;
            };
            let p = Vec3::from(r.origin) + hit.t as f32 * Vec3::from(r.dir);
            // Well inside the silhouette, where all of a pixel's samples meet the sphere.
            if p.z < 0.8 {
                continue;
            }
            let truth = p.normalize();
            let c = img.rgb[(y * 48 + x) as usize];
            let n = (Vec3::new(c[0], c[1], c[2]) * 2.0 - Vec3::ONE).normalize();
            let deg = |a: Vec3| a.dot(truth).clamp(-1.0, 1.0).acos().to_degrees();
            worst = worst.max(deg(n));
            let [a, b, c] = s.triangle(hit.id as usize);
            worst_flat = worst_flat.max(deg((b - a).cross(c - a).normalize()));
            checked += 1;
        }
    }
    assert!(checked > 200, "{checked} pixels checked");
    assert!(worst < 1.5, "worst smooth normal error {worst} degrees");
    assert!(
        worst_flat > 5.0,
        "the faces' own normals are off by {worst_flat} degrees"
    );
    // The octahedral encoding itself is exact to 1e-6 in the cosine.
    for v in [
        Vec3::X,
        -Vec3::Y,
        Vec3::new(0.3, -0.8, 0.52).normalize(),
        Vec3::new(-0.6, 0.1, -0.79).normalize(),
    ] {
        let p = gridray::render::path::oct_encode(v);
        let e = Vec3::new(
            ((p & 0xffff) as u16 as i16) as f32,
            ((p >> 16) as u16 as i16) as f32,
            0.0,
        ) / 32767.0;
        let mut n = Vec3::new(e.x, e.y, 1.0 - e.x.abs() - e.y.abs());
        if n.z < 0.0 {
            let (x, y) = (n.x, n.y);
            n.x = (1.0 - y.abs()) * x.signum();
            n.y = (1.0 - x.abs()) * y.signum();
        }
        assert!(n.normalize().dot(v) > 1.0 - 1e-6, "{v}");
    }
}

/// Buffers follow the scene: the built-in room (no emitters) makes no light buffers, a scene
/// without materials no material buffers, a flat scene no normals; the Cornell box has all three.
#[test]
fn buffers_only_for_what_the_scene_has() {
    let names = |s: &Scene| -> Vec<&'static str> {
        let o = PathOptions {
            width: 8,
            height: 8,
            spp: 1,
            ..Default::default()
        };
        let cam = gridray::scene::cameras::default_view(s);
        render(s, &cam, &o)
            .report
            .buffers
            .iter()
            .map(|b| b.0)
            .collect()
    };
    let room = names(&gridray::scene::cornell_room());
    assert!(
        !room.contains(&"emissive triangles") && !room.contains(&"emitted power"),
        "{room:?}"
    );
    assert!(room.contains(&"materials"));
    assert!(!room.contains(&"textures") && !room.contains(&"texture coordinates"));
    let plain = names(&common::soup(50, 0.1, 3));
    assert!(
        !plain.contains(&"materials") && !plain.contains(&"triangle materials"),
        "{plain:?}"
    );
    assert!(
        !plain.contains(&"corner normals"),
        "a soup of separate triangles is flat: {plain:?}"
    );
    let box_ = names(&cornell());
    for b in [
        "emissive triangles",
        "emitted power",
        "materials",
        "triangle materials",
    ] {
        assert!(box_.contains(&b), "{b} missing: {box_:?}");
    }
}

/// The Cornell box: its light glows with its own radiance (Ke 17 12 4) where the camera sees it,
/// and the two boxes (Kd 0, Ks 0.725) are not black: they reflect the room.
#[test]
fn cornell_box_light_glows_and_boxes_are_lit() {
    let o = PathOptions {
        width: 48,
        height: 48,
        spp: 16,
        bounces: 4,
        ..Default::default()
    };
    let img = render(&cornell(), &cornell_camera(), &o);
    let lightest = img
        .rgb
        .iter()
        .copied()
        .fold([0.0f32; 3], |m, p| if p[0] > m[0] { p } else { m });
    let near = |a: f32, b: f32| (a - b).abs() < 0.5;
    assert!(
        near(lightest[0], 17.0) && near(lightest[1], 12.0) && near(lightest[2], 4.0),
        "{lightest:?}"
    );
    // Where the boxes stand in this view (from the normals image): the tall box left of centre,
    // the short box right of it, lower down.
    let (tall, short) = ((15, 23, 21, 36), (24, 36, 31, 41));
    let stats = |(x0, x1, y0, y1): (usize, usize, usize, usize)| {
        let v: Vec<f32> = (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .map(|(x, y)| img.rgb[y * 48 + x].iter().sum::<f32>() / 3.0)
            .collect();
        (
            v.iter().sum::<f32>() / v.len() as f32,
            v.iter().copied().fold(0.0, f32::max),
        )
    };
    // Glossy Phong boxes mostly mirror the open front (black), but their faces that look at the
    // walls and the ceiling reflect them.
    for (name, r) in [("tall", tall), ("short", short)] {
        let (mean, max) = stats(r);
        assert!(
            mean > 1e-3 && max > 0.02,
            "{name} box: mean {mean}, brightest {max}"
        );
    }
    assert!(img.report.emitters == 2 && img.report.shadow_rays > 0);
}

/// Same seed, same device: the same EXR bytes; another seed: another image. An unknown
/// extension is refused before anything runs, and nothing is written.
#[test]
fn same_seed_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    let run = |out: &std::path::Path, seed: &str| {
        let o = run_gridray(
            &[
                "render",
                "scenes/cornell_box/CornellBox-Original.obj",
                "--size",
                "24x24",
                "--spp",
                "4",
                "--seed",
                seed,
                "-o",
                out.to_str().unwrap(),
            ],
            true,
        );
        assert!(o.status.success(), "{}", output_text(&o));
        std::fs::read(out).unwrap()
    };
    let a = run(&p("a.exr"), "7");
    let b = run(&p("b.exr"), "7");
    let c = run(&p("c.exr"), "8");
    assert!(a == b, "the same seed gave different images");
    assert!(a != c, "another seed gave the same image");
    let (w, h, rgb) = gridray::render::image_out::read_exr(&p("a.exr")).unwrap();
    assert_eq!((w, h, rgb.len()), (24, 24, 576));
    let o = run_gridray(
        &[
            "render",
            "--size",
            "8x8",
            "-o",
            p("x.jpg").to_str().unwrap(),
        ],
        false,
    );
    assert!(
        !o.status.success()
            && output_text(&o).contains("x.jpg")
            && output_text(&o).contains(".exr")
    );
    assert!(!p("x.jpg").exists());
}

/// `converge`: a reference, then 1, 2, 4 samples per pixel, each with its GPU time and relative
/// MSE; the error falls with the samples (slope near -1), the plot is a real image, and a
/// reference of the wrong size is refused naming the file.
#[test]
fn converge_reports_error_against_time() {
    let dir = tempfile::tempdir().unwrap();
    let (json, png, exr) = (
        dir.path().join("c.json"),
        dir.path().join("c.png"),
        dir.path().join("r.exr"),
    );
    let o = run_gridray(
        &[
            "converge",
            "--size",
            "16x16",
            "--reference-spp",
            "128",
            "--max-spp",
            "8",
            "--plot",
            png.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ],
        true,
    );
    assert!(o.status.success(), "{}", output_text(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let pts = v["result"]["points"].as_array().unwrap();
    let spp: Vec<u64> = pts.iter().map(|p| p["spp"].as_u64().unwrap()).collect();
    assert_eq!(spp, [1, 2, 4, 8]);
    let err: Vec<f64> = pts.iter().map(|p| p["rel_mse"].as_f64().unwrap()).collect();
    assert!(err[3] < err[0] / 3.0, "{err:?}");
    let slope = v["result"]["slope_spp"].as_f64().unwrap();
    assert!((-1.5..=-0.6).contains(&slope), "slope {slope}");
    assert!(image::open(&png).is_ok());
    let o = run_gridray(
        &[
            "render",
            "--size",
            "8x8",
            "--spp",
            "1",
            "-o",
            exr.to_str().unwrap(),
        ],
        false,
    );
    assert!(o.status.success(), "{}", output_text(&o));
    let o = run_gridray(
        &[
            "converge",
            "--size",
            "16x16",
            "--reference",
            exr.to_str().unwrap(),
        ],
        false,
    );
    assert!(
        !o.status.success() && output_text(&o).contains("r.exr") && output_text(&o).contains("8x8")
    );
}

/// A diffuse texture (`map_Kd`, with `vt` coordinates): a quad textured with 2x2 blocks of red,
/// green, blue and yellow texels, one bounce under a uniform sky, shows each texel's linear
/// colour (sRGB decoded) over its block; a scene without textures makes no texture buffers.
#[test]
fn diffuse_textures() {
    let dir = tempfile::tempdir().unwrap();
    let colours = [[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 0]];
    let tex = image::RgbImage::from_fn(4, 4, |x, y| {
        image::Rgb(colours[(x / 2 + 2 * (y / 2)) as usize])
    });
    tex.save(dir.path().join("t.png")).unwrap();
    std::fs::write(
        dir.path().join("q.mtl"),
        "newmtl tex\nKd 1 1 1\nmap_Kd t.png\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("q.obj"),
        "mtllib q.mtl\nv 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl tex\nf 1/1 4/4 3/3 2/2\n",
    )
    .unwrap();
    let s = gridray::scene::load(Some(dir.path().join("q.obj").to_str().unwrap())).unwrap();
    assert_eq!(s.texcoords.len(), 6);
    let cam = Camera {
        eye: Vec3::new(0.5, 2.0, 0.5),
        target: Vec3::new(0.5, 0.0, 0.5),
        up: Vec3::Z,
        fov_y_deg: 30.0,
    };
    let img = render(&s, &cam, &furnace(4, 1));
    assert!(img.report.buffers.iter().any(|b| b.0 == "textures"));
    let pure = |want: [f32; 3]| {
        img.rgb
            .iter()
            .filter(|p| (0..3).all(|c| (p[c] - want[c]).abs() < 0.02))
            .count()
    };
    let n = img.rgb.len();
    for want in [
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 1.0, 0.0],
    ] {
        assert!(
            pure(want) > n / 30,
            "{want:?}: {} of {n} pixels",
            pure(want)
        );
    }
}
