//! The validation messenger really reports: an invalid command is caught and counted.

use gridray::vk::{Context, ContextOptions, MemoryKind};

#[test]
fn validation_messages_are_counted() {
    if std::env::var("GRIDRAY_VALIDATE")
        .map(|v| v == "0")
        .unwrap_or(false)
    {
        println!("skipped: GRIDRAY_VALIDATE=0 disables validation");
        return;
    }
    let ctx = Context::new(&ContextOptions {
        validate: true,
        device: None,
        ray_tracing: false,
        kernel_stats: false,
    })
    .expect("context with validation");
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
