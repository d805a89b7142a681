//! The built-in scene: a Cornell-box-like room (red and green side walls, open front) with a tall
//! block, a short block and a sphere. It needs no file and renders in well under a second on lavapipe.

use super::Scene;
use crate::scene::Camera;
use glam::Vec3;

pub const BUILTIN_NAME: &str = "builtin";

struct Builder {
    scene: Scene,
}

impl Builder {
    fn colour(&mut self, rgb: [f32; 3]) -> u32 {
        self.scene.materials.push(super::Material::diffuse(rgb));
        (self.scene.materials.len() - 1) as u32
    }

    fn vertex(&mut self, p: Vec3) -> u32 {
        self.scene.positions.push(p.to_array());
        (self.scene.positions.len() - 1) as u32
    }

    fn tri(&mut self, a: u32, b: u32, c: u32, m: u32) {
        self.scene.indices.push([a, b, c]);
        self.scene.material.push(m);
    }

    fn quad(&mut self, p: [Vec3; 4], m: u32) {
        let v = p.map(|q| self.vertex(q));
        self.tri(v[0], v[1], v[2], m);
        self.tri(v[0], v[2], v[3], m);
    }

    /// An axis-aligned block rotated by `angle` around the vertical axis through its centre.
    fn block(&mut self, centre: Vec3, half: Vec3, angle: f32, m: u32) {
        let (s, c) = angle.sin_cos();
        let corner = |x: f32, y: f32, z: f32| {
            let l = Vec3::new(x * half.x, y * half.y, z * half.z);
            centre + Vec3::new(c * l.x + s * l.z, l.y, -s * l.x + c * l.z)
        };
        let faces = [
            [(-1., -1., 1.), (1., -1., 1.), (1., 1., 1.), (-1., 1., 1.)],
            [
                (1., -1., -1.),
                (-1., -1., -1.),
                (-1., 1., -1.),
                (1., 1., -1.),
            ],
            [
                (-1., -1., -1.),
                (-1., -1., 1.),
                (-1., 1., 1.),
                (-1., 1., -1.),
            ],
            [(1., -1., 1.), (1., -1., -1.), (1., 1., -1.), (1., 1., 1.)],
            [(-1., 1., 1.), (1., 1., 1.), (1., 1., -1.), (-1., 1., -1.)],
            [
                (-1., -1., -1.),
                (1., -1., -1.),
                (1., -1., 1.),
                (-1., -1., 1.),
            ],
        ];
        for f in faces {
            self.quad(f.map(|(x, y, z)| corner(x, y, z)), m);
        }
    }

    fn sphere(&mut self, centre: Vec3, r: f32, slices: u32, stacks: u32, m: u32) {
        let base = self.scene.positions.len() as u32;
        for i in 0..=stacks {
            let phi = std::f32::consts::PI * i as f32 / stacks as f32;
            for j in 0..slices {
                let theta = std::f32::consts::TAU * j as f32 / slices as f32;
                let d = Vec3::new(phi.sin() * theta.cos(), phi.cos(), phi.sin() * theta.sin());
                self.vertex(centre + r * d);
            }
        }
        let at = |i: u32, j: u32| base + i * slices + (j % slices);
        for i in 0..stacks {
            for j in 0..slices {
                let (a, b, c, d) = (at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j));
                if i > 0 {
                    self.tri(a, b, c, m);
                }
                if i + 1 < stacks {
                    self.tri(a, c, d, m);
                }
            }
        }
    }
}

pub fn cornell_room() -> Scene {
    let mut b = Builder {
        scene: Scene {
            name: BUILTIN_NAME.into(),
            ..Default::default()
        },
    };
    let white = b.colour([0.73, 0.73, 0.73]);
    let red = b.colour([0.65, 0.05, 0.05]);
    let green = b.colour([0.12, 0.45, 0.15]);
    let blue = b.colour([0.2, 0.3, 0.75]);
    let gold = b.colour([0.85, 0.65, 0.25]);
    let v = Vec3::new;
    // The room spans [-1, 1] x [0, 2] x [-1, 1]; the front (z = +1) is open.
    b.quad(
        [
            v(-1., 0., 1.),
            v(1., 0., 1.),
            v(1., 0., -1.),
            v(-1., 0., -1.),
        ],
        white,
    ); // floor
    b.quad(
        [
            v(-1., 2., -1.),
            v(1., 2., -1.),
            v(1., 2., 1.),
            v(-1., 2., 1.),
        ],
        white,
    ); // ceiling
    b.quad(
        [
            v(-1., 0., -1.),
            v(1., 0., -1.),
            v(1., 2., -1.),
            v(-1., 2., -1.),
        ],
        white,
    ); // back
    b.quad(
        [
            v(-1., 0., 1.),
            v(-1., 0., -1.),
            v(-1., 2., -1.),
            v(-1., 2., 1.),
        ],
        red,
    ); // left
    b.quad(
        [v(1., 0., -1.), v(1., 0., 1.), v(1., 2., 1.), v(1., 2., -1.)],
        green,
    ); // right
    b.quad(
        [
            v(-0.25, 1.999, -0.25),
            v(0.25, 1.999, -0.25),
            v(0.25, 1.999, 0.25),
            v(-0.25, 1.999, 0.25),
        ],
        white,
    ); // lamp
    b.block(v(-0.35, 0.6, -0.35), v(0.28, 0.6, 0.28), 0.3, white);
    b.block(v(0.4, 0.3, 0.3), v(0.3, 0.3, 0.3), -0.3, blue);
    b.sphere(v(0.35, 0.95, 0.25), 0.35, 48, 24, gold);
    let mut scene = b.scene;
    scene.camera = Some(Camera {
        eye: v(0., 1., 3.9),
        target: v(0., 1., 0.),
        up: v(0., 1., 0.),
        fov_y_deg: 38.0,
    });
    scene
}
