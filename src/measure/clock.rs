//! Bringing a GPU to its working clocks before a timed block. Drivers lower the clocks after a
//! second or two of idleness and, under the low duty cycle of a benchmark that waits for each
//! submission, may not raise them again: on the H100, bench --peers (whose CPU peers and float64
//! reference leave the GPU idle for seconds) saw the SM clock fall from 1980 to 345 MHz and every
//! later GPU figure 3-6x slower. So every timed GPU block is preceded by `settle`: a busy kernel
//! submitted back to back until its own duration stops changing, for longer where the GPU may
//! have idled before it.

use crate::vk::{Context, Kernel, KernelDesc, MemoryKind, PassTimer};
use anyhow::Result;
use std::time::Instant;

pub struct ClockSettler {
    kernel: Option<Kernel>,
    sink: Option<crate::vk::Buffer>,
    iters: u32,
    /// When the last settle ended (none yet: the GPU may have idled since the device opened).
    last_end: Option<Instant>,
}

/// What one `settle` saw: the busy kernel's first and last duration (their ratio is how far the
/// clocks were from settled) and the wall time it took.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Settled {
    pub first_ms: f64,
    pub last_ms: f64,
    pub wall_ms: f64,
}

const GROUPS: u32 = 4096;
/// Busy kernels of about this long, back to back, for at least `MIN_WALL_MS`.
const TARGET_MS: f64 = 2.0;
const MIN_WALL_MS: f64 = 150.0;
/// At least this long after the GPU may have idled for seconds (`settle_after_idle`): under load an
/// idle H100's SM clock stayed at 345 MHz for up to 0.3 s, or went to 615 MHz and held there about
/// 0.4 s, before it went to 1980 MHz, and three runs within 1% on such a step looked settled
/// (docs/results.md §28).
const MIN_WALL_IDLE_MS: f64 = 800.0;
/// A settle that follows this long without one (or is the first) may follow an idle GPU, and
/// takes `MIN_WALL_IDLE_MS`: drivers lower the clocks after a second or two of idleness, and a
/// timed block is milliseconds, so a longer gap is host work (a scene loaded, a CPU peer run).
const IDLE_GAP_MS: f64 = 1000.0;
const MAX_WALL_MS: f64 = 3000.0;

impl ClockSettler {
    /// Does nothing on CPU devices, whose clocks are the host's.
    pub fn new(ctx: &Context) -> Result<ClockSettler> {
        if !ctx.info.kind.is_gpu() {
            return Ok(ClockSettler {
                kernel: None,
                sink: None,
                iters: 0,
                last_end: None,
            });
        }
        let kernel = ctx.kernel(&KernelDesc::new("spin", crate::shaders::SPIN, 1, 4))?;
        let sink = ctx.buffer("spin sink", 16, MemoryKind::Device)?;
        Ok(ClockSettler {
            kernel: Some(kernel),
            sink: Some(sink),
            iters: 1 << 12,
            last_end: None,
        })
    }

    fn run(&self, ctx: &Context, iters: u32) -> Result<f64> {
        let (Some(k), Some(sink)) = (&self.kernel, &self.sink) else {
            return Ok(0.0);
        };
        let mut timer: PassTimer = ctx.pass_timer(1)?;
        let mut rec = ctx.recorder()?;
        rec.pass(&mut timer, "settle clocks", |r| {
            r.dispatch(k, &[sink], &iters.to_le_bytes(), [GROUPS, 1, 1])
        })?;
        rec.submit_and_wait()?;
        Ok(timer.times()?[0].ms)
    }

    /// Keeps the GPU busy until the busy kernel's duration is stable (three in a row within 1%)
    /// and at least `MIN_WALL_MS` have passed, or `MIN_WALL_IDLE_MS` where this is the first
    /// settle or the last one ended over `IDLE_GAP_MS` ago (the GPU may have idled since).
    pub fn settle(&mut self, ctx: &Context) -> Result<Settled> {
        let gap = self.last_end.map(|t| t.elapsed().as_secs_f64() * 1e3);
        self.settle_for(ctx, min_wall_after(gap))
    }

    /// `settle` as the settle step of `after_warmup_settled`.
    pub fn settler<'a>(&'a mut self, ctx: &'a Context) -> impl FnMut() -> Result<()> + 'a {
        move || self.settle(ctx).map(|_| ())
    }

    /// `settle` for at least `MIN_WALL_IDLE_MS`, for GPU work that follows seconds of host work
    /// (kernels compiled, a scene loaded), in which the GPU may have lowered its clocks to idle.
    pub fn settle_after_idle(&mut self, ctx: &Context) -> Result<Settled> {
        self.settle_for(ctx, MIN_WALL_IDLE_MS)
    }

    fn settle_for(&mut self, ctx: &Context, min_wall_ms: f64) -> Result<Settled> {
        if self.kernel.is_none() {
            return Ok(Settled::default());
        }
        let start = Instant::now();
        // Size the kernel once: double the chain until one dispatch takes TARGET_MS.
        let mut first = self.run(ctx, self.iters)?;
        while first < TARGET_MS && self.iters < (1 << 26) {
            self.iters *= 2;
            first = self.run(ctx, self.iters)?;
        }
        let iters = self.iters;
        let (last, wall) = busy_until_settled(
            first,
            || self.run(ctx, iters),
            || start.elapsed().as_secs_f64() * 1e3,
            min_wall_ms,
        )?;
        self.last_end = Some(Instant::now());
        Ok(Settled {
            first_ms: first,
            last_ms: last,
            wall_ms: wall,
        })
    }
}

/// The least time a settle takes after `gap` ms without one (none: the first settle).
fn min_wall_after(gap: Option<f64>) -> f64 {
    match gap {
        Some(g) if g <= IDLE_GAP_MS => MIN_WALL_MS,
        _ => MIN_WALL_IDLE_MS,
    }
}

/// Runs the busy kernel (`run`, its GPU ms) until three runs in a row lie within 1% of each other
/// and `min_wall_ms` have passed by `wall` (or `MAX_WALL_MS` have); returns the last run's time and
/// the wall time.
fn busy_until_settled(
    first: f64,
    mut run: impl FnMut() -> Result<f64>,
    mut wall: impl FnMut() -> f64,
    min_wall_ms: f64,
) -> Result<(f64, f64)> {
    let mut recent = vec![first];
    loop {
        let t = run()?;
        recent.push(t);
        let w = wall();
        let last3 = &recent[recent.len().saturating_sub(3)..];
        let (lo, hi) = last3.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
        let stable = last3.len() == 3 && hi <= lo * 1.01;
        if (stable && w >= min_wall_ms) || w >= MAX_WALL_MS {
            return Ok((t, w));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The busy kernel on a GPU whose clock, from idle, stays at its lowest step for 0.3 s and
    /// at a middle step for 0.4 s before its full clock (as the H100's did, docs/results.md §28):
    /// a 150 ms settle stops on the lowest step, the settle after idle at full clock.
    #[test]
    fn settle_after_idle_waits_past_the_clock_steps() {
        let clock_ms = |wall: f64| match wall {
            w if w < 300.0 => 5.7,
            w if w < 700.0 => 3.2,
            _ => 1.0,
        };
        let settle = |min_wall: f64| {
            let wall = std::cell::Cell::new(0.0f64);
            busy_until_settled(
                clock_ms(0.0),
                || {
                    let t = clock_ms(wall.get());
                    wall.set(wall.get() + t);
                    Ok(t)
                },
                || wall.get(),
                min_wall,
            )
            .unwrap()
        };
        let (short_last, short_wall) = settle(MIN_WALL_MS);
        assert_eq!(short_last, 5.7);
        assert!(short_wall < 300.0);
        let (idle_last, idle_wall) = settle(MIN_WALL_IDLE_MS);
        assert_eq!(idle_last, 1.0);
        assert!((MIN_WALL_IDLE_MS..MAX_WALL_MS).contains(&idle_wall));
    }

    /// The first settle, and one after more than a second without any, waits out an idle clock;
    /// settles between back-to-back timed blocks stay short.
    #[test]
    fn long_gaps_get_the_idle_settle() {
        assert_eq!(min_wall_after(None), MIN_WALL_IDLE_MS);
        assert_eq!(min_wall_after(Some(5.0)), MIN_WALL_MS);
        assert_eq!(min_wall_after(Some(IDLE_GAP_MS)), MIN_WALL_MS);
        assert_eq!(min_wall_after(Some(IDLE_GAP_MS + 1.0)), MIN_WALL_IDLE_MS);
        assert_eq!(min_wall_after(Some(4000.0)), MIN_WALL_IDLE_MS);
    }

    /// A clock that never settles ends at the cap.
    #[test]
    fn settle_ends_at_the_cap() {
        let wall = std::cell::Cell::new(0.0f64);
        let n = std::cell::Cell::new(0u32);
        let (_, w) = busy_until_settled(
            1.0,
            || {
                n.set(n.get() + 1);
                wall.set(wall.get() + 2.0);
                Ok(if n.get().is_multiple_of(2) { 1.0 } else { 1.5 })
            },
            || wall.get(),
            MIN_WALL_MS,
        )
        .unwrap();
        assert!((MAX_WALL_MS..MAX_WALL_MS + 3.0).contains(&w));
    }
}
