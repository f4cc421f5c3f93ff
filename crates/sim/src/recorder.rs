//! The recorder: samples chosen bus signals every `n` steps into a columnar [`Trace`].
//!
//! Columns are pre-allocated for the whole run, so recording never allocates in the loop; the
//! final state is always recorded, so cumulative meters end exactly where the run ended.
//! A run that outlasts the reservation (a mission that takes longer than its nominal time)
//! grows every column by an eighth at a time, not by the doubling a `Vec` would do: a 1 h run
//! recorded in full would otherwise hold up to twice its samples' memory.

use drivelab_core::signal::{Bus, Registry, SignalId};
use drivelab_core::trace::Trace;

/// Samples signals into a trace.
#[derive(Debug, Clone)]
pub struct Recorder {
    ids: Vec<SignalId>,
    every: u64,
    /// Steps until the next sample on the grid (a countdown: no division per step).
    countdown: u64,
    trace: Trace,
    last_step: Option<u64>,
}

impl Recorder {
    /// Records `ids` every `every` steps; reserves room for `expected_samples`.
    pub fn new(
        registry: &Registry,
        ids: Vec<SignalId>,
        every: u64,
        expected_samples: usize,
    ) -> Self {
        let names = ids
            .iter()
            .map(|id| registry.spec(*id).name.clone())
            .collect();
        let columns = ids
            .iter()
            .map(|_| Vec::with_capacity(expected_samples))
            .collect();
        Self {
            ids,
            every: every.max(1),
            countdown: 0,
            trace: Trace {
                time: Vec::with_capacity(expected_samples),
                names,
                columns,
            },
            last_step: None,
        }
    }

    /// Samples if `step` is on the recording grid (or `force`).
    #[inline]
    pub fn sample(&mut self, bus: &Bus, step: u64, t: f64, force: bool) {
        let on_grid = self.countdown == 0;
        self.countdown = if on_grid {
            self.every - 1
        } else {
            self.countdown - 1
        };
        if (on_grid || force) && self.last_step != Some(step) {
            if self.trace.time.len() == self.trace.time.capacity() {
                self.grow();
            }
            self.trace.time.push(t);
            for (col, id) in self.trace.columns.iter_mut().zip(&self.ids) {
                col.push(bus.get(*id));
            }
            self.last_step = Some(step);
        }
    }

    /// Room for an eighth more samples in every column (at least 1024).
    #[cold]
    fn grow(&mut self) {
        let more = (self.trace.time.capacity() / 8).max(1024);
        self.trace.time.reserve_exact(more);
        for c in &mut self.trace.columns {
            c.reserve_exact(more);
        }
    }

    /// Drops samples after time `t` (restoring a snapshot).
    pub fn truncate_after(&mut self, t: f64, step: u64) {
        let keep = self.trace.time.partition_point(|&x| x <= t + 1e-12);
        self.trace.time.truncate(keep);
        for c in &mut self.trace.columns {
            c.truncate(keep);
        }
        self.last_step = if keep > 0 { Some(step) } else { None };
        self.countdown = if keep > 0 {
            self.every - step % self.every - 1
        } else {
            0
        };
    }

    /// The trace so far.
    pub fn trace(&self) -> &Trace {
        &self.trace
    }

    /// Takes the trace out.
    pub fn into_trace(self) -> Trace {
        self.trace
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Past its reservation the recorder grows by an eighth (at least 1024 samples), so a
    /// long run holds at most about 1.13× its samples, not the up to 2× of doubling; every
    /// sample is kept in order.
    #[test]
    fn past_the_reservation_columns_grow_by_an_eighth() {
        let mut r = Registry::new();
        let a = r.register("A_Value_1", "test", "a value").unwrap();
        let mut bus = Bus::new(&r);
        let mut rec = Recorder::new(&r, vec![a], 1, 10);
        let n = 100_000u64;
        for k in 0..n {
            bus.set(a, k as f64);
            rec.sample(&bus, k, k as f64 * 1e-3, false);
        }
        let tr = &rec.trace;
        assert_eq!(tr.time.len(), n as usize);
        assert!(tr.columns[0]
            .iter()
            .enumerate()
            .all(|(i, &v)| v == i as f64));
        for cap in [tr.time.capacity(), tr.columns[0].capacity()] {
            assert!(
                cap as f64 <= 1.13 * n as f64 + 1024.0,
                "capacity {cap} for {n} samples"
            );
        }
    }
}
