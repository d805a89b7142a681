//! Scene files as users have them: multi-member gzip (as `cat a.gz b.gz` makes), a UTF-8 byte-order
//! mark, gzip recognised by content, a directory given as the scene, and a gzip bomb.

use std::io::Write;

mod common;
use common::{output_text, run_gridray};

fn gz(text: &str) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(text.as_bytes()).unwrap();
    e.finish().unwrap()
}

fn quads(n: usize, z: f32) -> String {
    let mut s = String::new();
    for i in 0..n {
        let x = i as f32;
        s += &format!(
            "v {x} 0 {z}\nv {} 0 {z}\nv {} 1 {z}\nv {x} 1 {z}\nf -4 -3 -2 -1\n",
            x + 1.0,
            x + 1.0
        );
    }
    s
}

#[test]
fn every_gzip_member_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("two.obj.gz");
    let mut bytes = gz(&quads(50, 0.0));
    bytes.extend(gz(&quads(70, 1.0)));
    std::fs::write(&p, bytes).unwrap();
    let s = gridray::scene::load(Some(p.to_str().unwrap())).unwrap();
    assert_eq!(s.triangle_count(), 2 * 120);
    // Gzip is recognised by its content, whatever the name.
    let q = dir.path().join("named.obj");
    std::fs::write(&q, gz(&quads(3, 0.0))).unwrap();
    assert_eq!(
        gridray::scene::load(Some(q.to_str().unwrap()))
            .unwrap()
            .triangle_count(),
        6
    );
}

#[test]
fn byte_order_mark_is_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bom.obj");
    std::fs::write(
        &p,
        [
            &[0xef, 0xbb, 0xbf][..],
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n",
        ]
        .concat(),
    )
    .unwrap();
    let s = gridray::scene::load(Some(p.to_str().unwrap())).unwrap();
    assert_eq!(s.positions.len(), 4);
    assert_eq!(s.indices, vec![[0, 1, 2], [0, 1, 3]]);
}

#[test]
fn directories_and_gzip_bombs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let o = run_gridray(&["build", dir.path().to_str().unwrap()], false);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        output_text(&o).contains("is a directory"),
        "{}",
        output_text(&o)
    );
    // 8 MiB of zeros in a few KiB, against a limit of 1 MiB.
    let bomb = dir.path().join("bomb.obj.gz");
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    e.write_all(&vec![b' '; 8 << 20]).unwrap();
    std::fs::write(&bomb, e.finish().unwrap()).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gridray"))
        .args(["build", bomb.to_str().unwrap()])
        .env("GRIDRAY_MAX_SCENE_BYTES", "1048576")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let t = output_text(&o);
    assert!(
        t.contains("bomb.obj.gz") && t.contains("more than 1048576 bytes"),
        "{t}"
    );
}

/// The PLY header for `v` vertices and `f` faces in `format`.
fn ply_header(format: &str, v: usize, f: usize, double: bool) -> Vec<u8> {
    let t = if double { "double" } else { "float" };
    format!(
        "ply\nformat {format} 1.0\ncomment made by the test\nelement vertex {v}\nproperty {t} x\nproperty {t} y\nproperty {t} z\nelement face {f}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    .into_bytes()
}

/// A unit quad (two triangles after the fan) and a triangle, in every PLY encoding.
#[test]
fn ply_in_every_encoding() {
    let verts = [
        [0.0f64, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.5, 0.5, 2.0],
    ];
    let faces: [&[i32]; 2] = [&[0, 1, 2, 3], &[0, 1, 4]];
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    // ASCII.
    let mut a = ply_header("ascii", 5, 2, false);
    for v in verts {
        a.extend(format!("{} {} {}\n", v[0], v[1], v[2]).bytes());
    }
    for f in faces {
        a.extend(
            format!(
                "{} {}\n",
                f.len(),
                f.iter()
                    .map(|i| i.to_string())
                    .collect::<Vec<_>>()
                    .join(" ")
            )
            .bytes(),
        );
    }
    files.push(("a.ply", a));
    // Binary, both byte orders, doubles for the big-endian one.
    for (name, format, big, double) in [
        ("le.ply", "binary_little_endian", false, false),
        ("be.ply", "binary_big_endian", true, true),
    ] {
        let mut b = ply_header(format, 5, 2, double);
        for v in verts {
            for c in v {
                match (double, big) {
                    (false, false) => b.extend((c as f32).to_le_bytes()),
                    (false, true) => b.extend((c as f32).to_be_bytes()),
                    (true, false) => b.extend(c.to_le_bytes()),
                    (true, true) => b.extend(c.to_be_bytes()),
                }
            }
        }
        for f in faces {
            b.push(f.len() as u8);
            for i in f {
                b.extend(if big {
                    i.to_be_bytes()
                } else {
                    i.to_le_bytes()
                });
            }
        }
        files.push((name, b));
    }
    files.push(("a.ply.gz", gz(std::str::from_utf8(&files[0].1).unwrap())));
    for (name, bytes) in files {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let s = gridray::scene::load(Some(p.to_str().unwrap()))
            .unwrap_or_else(|e| panic!("{name}: {e:#}"));
        assert_eq!(s.indices, vec![[0, 1, 2], [0, 2, 3], [0, 1, 4]], "{name}");
        assert_eq!(s.positions[4], [0.5, 0.5, 2.0], "{name}");
    }
    // A broken one names the file.
    let p = dir.path().join("bad.ply");
    std::fs::write(
        &p,
        b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n1\n",
    )
    .unwrap();
    let e = format!(
        "{:#}",
        gridray::scene::load(Some(p.to_str().unwrap()))
            .err()
            .unwrap()
    );
    assert!(e.contains("bad.ply"), "{e}");
}

/// The shared bunny, written back to binary PLY, loads to the same triangles.
#[test]
fn shared_bunny_through_ply() {
    let obj =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes/bunny/bunny.obj");
    if !obj.exists() {
        println!(
            "skipping: {} not found (the shared scenes are not on this machine)",
            obj.display()
        );
        return;
    }
    let s = gridray::scene::load(Some(obj.to_str().unwrap())).unwrap();
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        s.positions.len(),
        s.indices.len()
    )
    .into_bytes();
    for p in &s.positions {
        p.iter().for_each(|c| b.extend(c.to_le_bytes()));
    }
    for t in &s.indices {
        b.push(3);
        t.iter().for_each(|i| b.extend(i.to_le_bytes()));
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bunny.ply");
    std::fs::write(&p, b).unwrap();
    let back = gridray::scene::load(Some(p.to_str().unwrap())).unwrap();
    assert_eq!(back.triangle_count(), 69_451);
    assert_eq!(back.positions, s.positions);
    assert_eq!(back.indices, s.indices);
}

/// A glTF triangle pair under a translated, scaled node, with a material; as .gltf + .bin and .glb.
#[test]
fn gltf_and_glb_with_transforms_and_materials() {
    let mut bin = Vec::new();
    for p in [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
    ] {
        p.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for i in [0u16, 1, 2, 1, 3, 2] {
        bin.extend(i.to_le_bytes());
    }
    let json = |uri: Option<&str>| {
        let uri = uri.map(|u| format!(r#""uri": "{u}","#)).unwrap_or_default();
        format!(
            r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}],
"nodes": [{{"children": [1], "translation": [10, 0, 0]}}, {{"mesh": 0, "scale": [2, 2, 2]}}],
"meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1, "material": 0}}]}}],
"materials": [{{"pbrMetallicRoughness": {{"baseColorFactor": [0.8, 0.2, 0.1, 1]}}, "emissiveFactor": [1, 0.5, 0]}}],
"buffers": [{{{uri} "byteLength": {len}}}],
"bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": 48}}, {{"buffer": 0, "byteOffset": 48, "byteLength": 12}}],
"accessors": [{{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}},
              {{"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}}]}}"#,
            len = bin.len()
        )
    };
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("m.bin"), &bin).unwrap();
    std::fs::write(dir.path().join("m.gltf"), json(Some("m.bin"))).unwrap();
    // GLB: header, JSON chunk (padded with spaces), BIN chunk (padded with zeros).
    let mut j = json(None).into_bytes();
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let mut bb = bin.clone();
    while bb.len() % 4 != 0 {
        bb.push(0);
    }
    let mut glb = Vec::new();
    glb.extend(b"glTF");
    glb.extend(2u32.to_le_bytes());
    glb.extend(((12 + 8 + j.len() + 8 + bb.len()) as u32).to_le_bytes());
    glb.extend((j.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(&j);
    glb.extend((bb.len() as u32).to_le_bytes());
    glb.extend(b"BIN\0");
    glb.extend(&bb);
    std::fs::write(dir.path().join("m.glb"), glb).unwrap();
    for name in ["m.gltf", "m.glb"] {
        let p = dir.path().join(name);
        let s = gridray::scene::load(Some(p.to_str().unwrap()))
            .unwrap_or_else(|e| panic!("{name}: {e:#}"));
        assert_eq!(s.indices, vec![[0, 1, 2], [1, 3, 2]], "{name}");
        assert_eq!(
            s.positions[3],
            [12.0, 2.0, 0.0],
            "{name}: transforms applied"
        );
        assert_eq!(s.albedo(0), [0.8, 0.2, 0.1], "{name}");
        assert_eq!(
            s.materials[s.material[0] as usize].ke,
            [1.0, 0.5, 0.0],
            "{name}"
        );
    }
    // A missing buffer names the file.
    std::fs::remove_file(dir.path().join("m.bin")).unwrap();
    let p = dir.path().join("m.gltf");
    let e = format!(
        "{:#}",
        gridray::scene::load(Some(p.to_str().unwrap()))
            .err()
            .unwrap()
    );
    assert!(e.contains("m.gltf") && e.contains("buffers"), "{e}");
}

/// A face before its vertices is accepted when every index resolves, and refused naming the line
/// when one does not.
#[test]
fn faces_resolve_or_name_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let ok = dir.path().join("ok.obj");
    std::fs::write(&ok, "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
    assert_eq!(
        gridray::scene::load(Some(ok.to_str().unwrap()))
            .unwrap()
            .triangle_count(),
        1
    );
    for (text, line) in [
        ("f 1 2 4\nv 0 0 0\nv 1 0 0\nv 0 1 0\n", "line 1"),
        ("v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n", "line 3"),
    ] {
        let p = dir.path().join("bad.obj");
        std::fs::write(&p, text).unwrap();
        let e = format!(
            "{:#}",
            gridray::scene::load(Some(p.to_str().unwrap()))
                .err()
                .unwrap()
        );
        assert!(e.contains("bad.obj") && e.contains(line), "{e}");
    }
}
