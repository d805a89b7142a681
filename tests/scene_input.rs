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
