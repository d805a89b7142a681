//! The validation messenger really reports: an invalid command is caught and counted.

use gridray::vk::{Context, ContextOptions, MemoryKind};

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
    let size = 256u64;
    let make = |name| ctx.buffer(name, size, MemoryKind::Device).unwrap();
    let (a, b, c, d, host) = (make("a"), make("b"), make("c"), make("d"), make("host"));
    let copies = [
        make("a copy"),
        make("b copy"),
        make("c copy"),
        make("d copy"),
    ];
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
