//! The validation messenger really reports: an invalid command is caught and counted.

use gridray::vk::{Buffer, Context, ContextOptions, MemoryKind, Recorder};

/// A context with the validation layer, or None (with the reason printed) where
/// `GRIDRAY_VALIDATE=0` turns it off.
fn validating_context() -> Option<Context> {
    if std::env::var("GRIDRAY_VALIDATE")
        .map(|v| v == "0")
        .unwrap_or(false)
    {
        println!("skipped: GRIDRAY_VALIDATE=0 disables validation");
        return None;
    }
    let ctx = Context::new(&ContextOptions {
        validate: true,
        device: None,
        ray_tracing: false,
        kernel_stats: false,
    })
    .expect("context with validation");
    Some(ctx)
}

/// The bytes of each buffer the recorder tests make.
const SIZE: u64 = 256;

/// Device buffers of `SIZE` bytes, one per name.
fn buffers<const N: usize>(ctx: &Context, names: [&str; N]) -> [Buffer; N] {
    names.map(|name| ctx.buffer(name, SIZE, MemoryKind::Device).unwrap())
}

#[test]
fn validation_messages_are_counted() {
    let Some(ctx) = validating_context() else {
        return;
    };
    assert!(ctx.validation);
    assert!(ctx.validation_messages().is_empty());
    let buf = ctx.buffer("target", 64, MemoryKind::Device).unwrap();
    {
        // vkCmdUpdateBuffer requires a 4-byte aligned offset: recording this is invalid usage.
        let mut rec = ctx.recorder().unwrap();
        rec.update(&buf, 2, &[0u8; 4]);
        // Dropped without submitting.
    }
    let msgs = ctx.validation_messages();
    assert!(!msgs.is_empty(), "the misaligned update was not reported");
    assert!(msgs.iter().any(|m| m.contains("dstOffset")), "{msgs:?}");
}

/// Fills recorded ahead of their use (`Recorder::fill_early`) are waited for where they are used
/// (`fill_ready`): after a barrier that made one visible, after a barrier towards the host only
/// (which must not count), with another value than the early fill's, and with no early fill at
/// all. Each buffer is then read by a copy in the same submission, which the synchronisation
/// validation follows (it cannot follow the kernels' device addresses), so a fill left unwaited
/// is a reported hazard; the copies must also hold the right values.
#[test]
fn early_fills_are_waited_for() {
    let Some(ctx) = validating_context() else {
        return;
    };
    let size = SIZE;
    let [a, b, c, d, host] = buffers(&ctx, ["a", "b", "c", "d", "host"]);
    let copies = buffers(&ctx, ["a copy", "b copy", "c copy", "d copy"]);
    let mut rec = ctx.recorder().unwrap();
    rec.fill_early(&a, 7);
    rec.barrier(&[]);
    rec.fill_ready(&a, 7);
    rec.fill_early(&b, 9);
    rec.host_barrier(&[&host]);
    rec.fill_ready(&b, 9);
    rec.fill_early(&c, 5);
    rec.fill_ready(&c, 6);
    rec.fill_ready(&d, 3);
    for (src, dst) in [&a, &b, &c, &d].into_iter().zip(&copies) {
        rec.copy(src, dst, 0, 0, size);
    }
    rec.submit_and_wait().unwrap();
    for (dst, want) in copies.iter().zip([7u32, 9, 6, 3]) {
        let got: Vec<u32> = ctx.read_pod(dst).unwrap();
        assert!(got.iter().all(|&w| w == want), "{got:?} instead of {want}");
    }
    let msgs = ctx.validation_messages();
    assert!(msgs.is_empty(), "{msgs:?}");
}

/// Commands recorded beside the next ones (`Recorder::beside`): the body's own barriers are
/// recorded between its commands, its trailing barrier joins the next barrier towards device
/// commands (past one towards the host), and the submission's end records one still held. Every
/// buffer is read by a copy the synchronisation validation follows, so a barrier lost on the
/// way is a reported hazard; the copies must also hold the right values. (A held barrier that
/// joined the barrier towards the host would still be ordered by the next one, which names
/// other buffers: the validation does not report that missing visibility.)
#[test]
fn barriers_held_beside_are_waited_for() {
    let Some(ctx) = validating_context() else {
        return;
    };
    let size = SIZE;
    let [a, b, c, d, e, f, g, h, k, l, host] = buffers(
        &ctx,
        ["a", "b", "c", "d", "e", "f", "g", "h", "k", "l", "host"],
    );
    // A fill with its barrier, beside what comes next.
    let fill_beside = |rec: &mut Recorder, b: &Buffer, value| {
        rec.beside(|r| {
            r.fill(b, value);
            r.barrier(&[b]);
            Ok(())
        })
        .unwrap()
    };
    let mut rec = ctx.recorder().unwrap();
    rec.fill(&a, 1);
    rec.barrier(&[&a]);
    // A chain within the body (b is read right after its write), its end held.
    rec.beside(|r| {
        r.copy(&a, &b, 0, 0, size);
        r.barrier(&[&b]);
        r.copy(&b, &c, 0, 0, size);
        r.barrier(&[&c]);
        Ok(())
    })
    .unwrap();
    // Beside the body: touches none of its buffers; its barrier carries the held one.
    rec.fill(&d, 2);
    rec.barrier(&[&d]);
    rec.copy(&c, &e, 0, 0, size);
    rec.copy(&d, &f, 0, 0, size);
    // A barrier towards the host does not carry it; the next one towards the device does.
    fill_beside(&mut rec, &g, 3);
    rec.host_barrier(&[&host]);
    rec.barrier(&[&f]);
    rec.copy(&g, &h, 0, 0, size);
    // Held at the submission's end: read by the next submission.
    fill_beside(&mut rec, &k, 4);
    rec.submit_and_wait().unwrap();
    let mut rec = ctx.recorder().unwrap();
    rec.copy(&k, &l, 0, 0, size);
    rec.submit_and_wait().unwrap();
    for (dst, want) in [(&e, 1u32), (&f, 2), (&h, 3), (&l, 4)] {
        let got: Vec<u32> = ctx.read_pod(dst).unwrap();
        assert!(got.iter().all(|&w| w == want), "{got:?} instead of {want}");
    }
    let msgs = ctx.validation_messages();
    assert!(msgs.is_empty(), "{msgs:?}");
}
