//! Rigid twins already simulated, kept for the next job that needs the very same twin.
//!
//! A job compared with its rigid twin (the default baseline) used to simulate that twin every
//! time, as long as the job itself. Repeated tests of one specimen on one bench with one
//! excitation and one seed (seed 001's config 1 submitted twenty times, a nightly regression)
//! need the same twin each time: [`TwinCache::get_or_run`] simulates it once and hands the
//! recording to every later job whose twin it is.
//!
//! **The key is the twin's whole spec** ([`twin_key`]): its bench with every resolved
//! parameter, its payload (the loose parts merged rigidly), its excitation, sample rate, noise
//! scale and noise seed (the job's seed mixed by [`crate::pipeline::twin_seed`], so jobs of
//! different seeds never share a twin). These are everything the simulator's samples depend
//! on: `ValidJob::run` is a pure function of the spec. The key writes every field and every
//! number's exact bits (`twin_key`), so two specs with one key are the same spec and a kept
//! twin can never serve a job whose twin would differ by a single bit.
//!
//! Only completed twins are kept. A twin being simulated is marked pending: a job that needs
//! it meanwhile waits for it (its own run goes on beside) instead of simulating it a second
//! time, and simulates it itself when the first one is cancelled or fails. The cache holds
//! at most its budget of samples (least recently used twins go first; a twin larger than the
//! budget is not kept), and twins unused for [`TwinCache::max_idle`] are dropped on the next
//! look-up or [`TwinCache::expire`].

use std::sync::{Arc, Condvar, Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

use hexbench_analysis::Recording;
use hexbench_sim::{JobSpec, SimError};

use crate::bridge::take_recording;

/// The process' cache: 40 MB (two 90 s twins of 24 channels at 1 kHz), twins idle for 60 s
/// dropped.
pub fn global() -> &'static TwinCache {
    static CACHE: OnceLock<TwinCache> = OnceLock::new();
    CACHE.get_or_init(|| TwinCache::new(40_000_000, Duration::from_secs(60)))
}

/// The cache key of a twin spec: its whole `Debug` text. Every type of a spec derives
/// `Debug`, which names every field (also any that JSON would skip) and writes every number in
/// its shortest form that reads back to the same bits (so distinct values, `-0.0` and `0.0`
/// included, give distinct text): two specs with one key are the same spec, bit for bit.
/// (Their JSON text would do too, but does not always read back to the same bits, and writes
/// NaN as `null`.) `None` when the text holds a `NaN` or an infinity, whose bits the text does
/// not tell (or a name that reads so): such a twin is simulated, never kept.
pub fn twin_key(spec: &JobSpec) -> Option<String> {
    let key = format!("{spec:?}");
    (!key.contains("NaN") && !key.contains("inf")).then_some(key)
}

/// How the twin was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Simulated for this job.
    Simulated,
    /// Simulated earlier (or by another job at the same time) for a job with the same twin.
    Reused,
}

#[derive(Debug)]
struct Entry {
    key: String,
    /// `None` while it is being simulated.
    twin: Option<Arc<Recording>>,
    bytes: usize,
    last_used: Instant,
}

/// Twins already simulated, by [`twin_key`] (see the module doc).
#[derive(Debug)]
pub struct TwinCache {
    budget_bytes: usize,
    max_idle: Duration,
    entries: Mutex<Vec<Entry>>,
    changed: Condvar,
}

/// Removes a pending entry when its simulation ends without a twin (failed, cancelled or
/// panicked), so that a job waiting for it simulates it itself.
struct Pending<'a> {
    cache: &'a TwinCache,
    key: &'a str,
}

impl Drop for Pending<'_> {
    fn drop(&mut self) {
        let mut entries = self.cache.lock();
        entries.retain(|e| !(e.key == self.key && e.twin.is_none()));
        drop(entries);
        self.cache.changed.notify_all();
    }
}

fn bytes_of(r: &Recording) -> usize {
    r.channels.iter().chain(&r.commands).map(|c| c.samples.len() * std::mem::size_of::<f64>()).sum()
}

impl TwinCache {
    /// A cache of at most `budget_bytes` of samples whose twins go after `max_idle` unused
    /// (a budget of 0 keeps nothing: every twin is simulated).
    pub fn new(budget_bytes: usize, max_idle: Duration) -> Self {
        Self { budget_bytes, max_idle, entries: Mutex::new(Vec::new()), changed: Condvar::new() }
    }

    /// How long an unused twin is kept.
    pub fn max_idle(&self) -> Duration {
        self.max_idle
    }

    fn lock(&self) -> MutexGuard<'_, Vec<Entry>> {
        // The entries stay consistent whatever panicked while holding the lock.
        self.entries.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Drops the twins unused for longer than [`TwinCache::max_idle`].
    pub fn expire(&self) {
        let max_idle = self.max_idle;
        self.lock().retain(|e| e.twin.is_none() || e.last_used.elapsed() <= max_idle);
    }

    /// Twins kept, and their samples' bytes.
    pub fn len_and_bytes(&self) -> (usize, usize) {
        let entries = self.lock();
        (entries.iter().filter(|e| e.twin.is_some()).count(), entries.iter().map(|e| e.bytes).sum())
    }

    /// The recording of the rigid twin `twin`: a kept one, or validated and simulated now
    /// (then kept). A kept twin is not validated again: its spec, the very same bit for bit,
    /// was validated when it was simulated (validation is a pure function of the spec, and
    /// its trajectory check costs about 16 ms of a config-1 job). `progress` gets the twin's
    /// fraction done (0 while waiting for another job's simulation of it) and returns `false`
    /// to cancel. `Ok(None)` when cancelled.
    ///
    /// # Errors
    /// When the twin's spec is invalid or its simulation fails.
    pub fn get_or_run(&self, twin: &JobSpec, progress: &mut dyn FnMut(f64) -> bool) -> Result<Option<(Arc<Recording>, Source)>, SimError> {
        let key = if self.budget_bytes == 0 { None } else { twin_key(twin) };
        let Some(key) = key else {
            let mut out = twin.validate()?.run(progress)?;
            return Ok(out.completed.then(|| (Arc::new(take_recording(&mut out)), Source::Simulated)));
        };
        let mut entries = self.lock();
        loop {
            let max_idle = self.max_idle;
            entries.retain(|e| e.twin.is_none() || e.last_used.elapsed() <= max_idle);
            match entries.iter_mut().find(|e| e.key == key) {
                Some(Entry { twin: Some(t), last_used, .. }) => {
                    *last_used = Instant::now();
                    return Ok(Some((t.clone(), Source::Reused)));
                }
                Some(_) => {
                    // Another job simulates it: wait, and keep answering cancellation.
                    drop(entries);
                    if !progress(0.0) {
                        return Ok(None);
                    }
                    entries = self.lock();
                    entries = self.changed.wait_timeout(entries, Duration::from_millis(20)).unwrap_or_else(|e| e.into_inner()).0;
                }
                None => break,
            }
        }
        entries.push(Entry { key: key.clone(), twin: None, bytes: 0, last_used: Instant::now() });
        drop(entries);
        let pending = Pending { cache: self, key: &key };
        let mut out = twin.validate()?.run(progress)?;
        if !out.completed {
            return Ok(None);
        }
        let rec = Arc::new(take_recording(&mut out));
        drop(out);
        let bytes = bytes_of(&rec);
        let mut entries = self.lock();
        entries.retain(|e| e.key != key);
        if bytes <= self.budget_bytes {
            // Least recently used first out, until the new twin fits.
            while entries.iter().map(|e| e.bytes).sum::<usize>() + bytes > self.budget_bytes {
                let Some(oldest) =
                    entries.iter().enumerate().filter(|(_, e)| e.twin.is_some()).min_by_key(|(_, e)| e.last_used).map(|(i, _)| i)
                else {
                    break;
                };
                entries.remove(oldest);
            }
            entries.push(Entry { key: key.clone(), twin: Some(rec.clone()), bytes, last_used: Instant::now() });
        }
        drop(entries);
        // Wakes the waiters (the entry is ready, or gone when it did not fit).
        drop(pending);
        Ok(Some((rec, Source::Simulated)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bridge::recording_of;
    use crate::pipeline::twin_seed;

    /// Seed 001's config 1 shortened to 5 s, and its rigid twin.
    fn config1_twin(seed: u64) -> hexbench_sim::ValidJob {
        let text = include_str!("../../tests/faults/seed001-config1.json");
        let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
        v["job"]["excitation"]["duration_s"] = serde_json::json!(5.0);
        v["job"]["seed"] = serde_json::json!(seed);
        let job: JobSpec = serde_json::from_value(v["job"].clone()).unwrap();
        job.rigid_twin(twin_seed(job.seed)).validate().unwrap()
    }

    /// Every sample's bits, with the channels' names and units.
    fn bits(r: &Recording) -> Vec<(String, String, Vec<u64>)> {
        r.channels
            .iter()
            .chain(&r.commands)
            .map(|c| (c.name.clone(), c.unit.clone(), c.samples.iter().map(|x| x.to_bits()).collect()))
            .collect()
    }

    #[test]
    fn a_reused_twin_has_exactly_the_samples_of_one_simulated_again() {
        let cache = TwinCache::new(40_000_000, Duration::from_secs(60));
        let twin = config1_twin(101);
        let (first, how) = cache.get_or_run(twin.spec(), &mut |_| true).unwrap().unwrap();
        assert_eq!(how, Source::Simulated);
        // The same twin, validated again from its spec (as the next job of the same specimen
        // does), is served from the cache...
        let again = twin.spec().clone().validate().unwrap();
        let (reused, how) = cache.get_or_run(again.spec(), &mut |_| true).unwrap().unwrap();
        assert_eq!(how, Source::Reused);
        assert!(Arc::ptr_eq(&first, &reused));
        // ...and is bit for bit what simulating it once more gives.
        let fresh = recording_of(&again.run(&mut |_| true).unwrap());
        assert_eq!(reused.sample_rate_hz.to_bits(), fresh.sample_rate_hz.to_bits());
        assert_eq!(bits(&reused), bits(&fresh));
        assert!(reused.len() == 5001 && reused.channels.len() == 18 && reused.commands.len() == 6);
        assert_eq!(cache.len_and_bytes(), (1, 24 * 5001 * 8));
    }

    #[test]
    fn another_seed_or_specimen_is_another_twin() {
        let cache = TwinCache::new(40_000_000, Duration::from_secs(60));
        let a = config1_twin(101);
        cache.get_or_run(a.spec(), &mut |_| true).unwrap().unwrap();
        let b = config1_twin(102);
        let (rec_b, how) = cache.get_or_run(b.spec(), &mut |_| true).unwrap().unwrap();
        assert_eq!(how, Source::Simulated, "another seed is another twin's noise");
        assert_eq!(bits(&rec_b), bits(&recording_of(&b.run(&mut |_| true).unwrap())));
        // A heavier body P, and the same spec with one parameter's bits changed, are other
        // twins too.
        let mut heavier = a.spec().clone();
        heavier.payload.mass_kg = f64::from_bits(heavier.payload.mass_kg.to_bits() + 1);
        assert_ne!(twin_key(&heavier), twin_key(a.spec()));
        let (_, how) = cache.get_or_run(&heavier, &mut |_| true).unwrap().unwrap();
        assert_eq!(how, Source::Simulated);
        assert_eq!(cache.len_and_bytes().0, 3);
    }

    #[test]
    fn the_key_tells_every_bit_of_the_spec_and_refuses_what_it_cannot_tell() {
        let spec = config1_twin(101).spec().clone();
        let key = twin_key(&spec).unwrap();
        assert_eq!(twin_key(&spec.clone().validate().unwrap().spec().clone()).unwrap(), key, "the same spec, the same key");
        let mut zero = spec.clone();
        zero.payload.cog_m[0] = -0.0;
        assert_ne!(twin_key(&zero).unwrap(), key, "-0.0 and 0.0 are other keys");
        let mut nan = spec.clone();
        nan.payload.cog_m[0] = f64::NAN;
        assert_eq!(twin_key(&nan), None);
        nan.payload.cog_m[0] = f64::INFINITY;
        assert_eq!(twin_key(&nan), None);
        let mut other_seed = spec;
        other_seed.seed += 1;
        assert_ne!(twin_key(&other_seed).unwrap(), key);
    }

    #[test]
    fn a_job_needing_a_twin_being_simulated_waits_for_it_and_simulates_it_when_that_is_cancelled() {
        let cache = TwinCache::new(40_000_000, Duration::from_secs(60));
        let twin = config1_twin(7);
        let fresh = bits(&recording_of(&twin.run(&mut |_| true).unwrap()));
        // Two at once: one simulates, the other waits and gets the same recording.
        let (a, b) = std::thread::scope(|s| {
            let a = s.spawn(|| cache.get_or_run(twin.spec(), &mut |_| true).unwrap().unwrap());
            let b = s.spawn(|| cache.get_or_run(twin.spec(), &mut |_| true).unwrap().unwrap());
            (a.join().unwrap(), b.join().unwrap())
        });
        let mut how = [a.1, b.1];
        how.sort_by_key(|h| *h == Source::Reused);
        assert_eq!(how, [Source::Simulated, Source::Reused]);
        assert!(Arc::ptr_eq(&a.0, &b.0) && bits(&a.0) == fresh);
        // A simulation cancelled part-way keeps nothing, and a job waiting for it simulates the
        // twin itself.
        let cache = TwinCache::new(40_000_000, Duration::from_secs(60));
        let started = std::sync::Barrier::new(2);
        let (cancelled, waited) = std::thread::scope(|s| {
            let first = s.spawn(|| {
                let mut calls = 0;
                cache.get_or_run(twin.spec(), &mut |_| {
                    calls += 1;
                    if calls == 1 {
                        started.wait();
                        // Let the other job find the twin pending.
                        std::thread::sleep(Duration::from_millis(100));
                    }
                    calls < 5
                })
            });
            started.wait();
            let second = s.spawn(|| cache.get_or_run(twin.spec(), &mut |_| true));
            (first.join().unwrap().unwrap(), second.join().unwrap().unwrap())
        });
        assert!(cancelled.is_none());
        let (rec, how) = waited.unwrap();
        assert_eq!(how, Source::Simulated);
        assert_eq!(bits(&rec), fresh);
    }

    #[test]
    fn the_budget_keeps_the_recently_used_twins_and_idle_ones_expire() {
        let one = 24 * 5001 * 8;
        let cache = TwinCache::new(2 * one, Duration::from_millis(200));
        let [a, b, c] = [1, 2, 3].map(config1_twin);
        for t in [&a, &b, &a, &c] {
            cache.get_or_run(t.spec(), &mut |_| true).unwrap().unwrap();
        }
        // b was the least recently used when c came.
        assert_eq!(cache.len_and_bytes(), (2, 2 * one));
        assert_eq!(cache.get_or_run(a.spec(), &mut |_| true).unwrap().unwrap().1, Source::Reused);
        assert_eq!(cache.get_or_run(b.spec(), &mut |_| true).unwrap().unwrap().1, Source::Simulated);
        std::thread::sleep(Duration::from_millis(250));
        cache.expire();
        assert_eq!(cache.len_and_bytes(), (0, 0));
        // Too large for the budget: simulated, not kept.
        let small = TwinCache::new(one - 1, Duration::from_secs(60));
        for _ in 0..2 {
            assert_eq!(small.get_or_run(a.spec(), &mut |_| true).unwrap().unwrap().1, Source::Simulated);
        }
        assert_eq!(small.len_and_bytes(), (0, 0));
    }
}
