//! Sliding-window extrema and medians for windows whose both ends only move forward.

use std::collections::VecDeque;

/// Minimum and maximum of `x[a..b]` for a sequence of windows with non-decreasing `a` and `b`,
/// in amortised O(1) per window (monotone deques of indices).
#[derive(Debug)]
pub(crate) struct SlidingMinMax<'a> {
    x: &'a [f64],
    end: usize,
    min: VecDeque<usize>,
    max: VecDeque<usize>,
}

impl<'a> SlidingMinMax<'a> {
    pub(crate) fn new(x: &'a [f64]) -> Self {
        Self { x, end: 0, min: VecDeque::new(), max: VecDeque::new() }
    }

    /// `(min, max)` of `x[a..b]`, `(inf, -inf)` when empty. `a` and `b` must not decrease
    /// between calls.
    pub(crate) fn range(&mut self, a: usize, b: usize) -> (f64, f64) {
        let b = b.min(self.x.len());
        while self.end < b {
            let v = self.x[self.end];
            while self.min.back().is_some_and(|&i| self.x[i] >= v) {
                self.min.pop_back();
            }
            self.min.push_back(self.end);
            while self.max.back().is_some_and(|&i| self.x[i] <= v) {
                self.max.pop_back();
            }
            self.max.push_back(self.end);
            self.end += 1;
        }
        while self.min.front().is_some_and(|&i| i < a) {
            self.min.pop_front();
        }
        while self.max.front().is_some_and(|&i| i < a) {
            self.max.pop_front();
        }
        if a >= b {
            return (f64::INFINITY, f64::NEG_INFINITY);
        }
        (self.min.front().map_or(f64::INFINITY, |&i| self.x[i]), self.max.front().map_or(f64::NEG_INFINITY, |&i| self.x[i]))
    }
}

/// The integer whose signed order is `f64::total_cmp`'s order (the transform `total_cmp`
/// itself applies): the sign bit stays, and the other bits of a negative value are flipped.
/// It is its own inverse.
#[inline]
fn total_order_key(bits: u64) -> i64 {
    let k = bits as i64;
    k ^ (((k >> 63) as u64) >> 1) as i64
}

/// Median (the element at index `len / 2` in `total_cmp` order, as `select_nth_unstable_by`
/// would pick) of `x[a..b]` for a sequence of windows with non-decreasing `a` and `b`. The
/// window is kept sorted and updated incrementally (binary search plus a short move per sample
/// entering or leaving), instead of a selection over the whole window per call. The window
/// holds [`total_order_key`]s: integer comparisons, in the order of `total_cmp`.
#[derive(Debug)]
pub(crate) struct SlidingMedian {
    keys: Vec<i64>,
    lo: usize,
    hi: usize,
    sorted: Vec<i64>,
}

impl SlidingMedian {
    pub(crate) fn new(x: &[f64]) -> Self {
        Self { keys: x.iter().map(|v| total_order_key(v.to_bits())).collect(), lo: 0, hi: 0, sorted: Vec::new() }
    }

    /// Median of `x[a..b]` (`a < b <= x.len()`); `a` and `b` must not decrease between calls.
    ///
    /// # Panics
    /// If the window is empty or out of range.
    pub(crate) fn median(&mut self, a: usize, b: usize) -> f64 {
        assert!(a < b && b <= self.keys.len(), "bad window {a}..{b}");
        if a >= self.hi {
            self.sorted.clear();
            self.lo = a;
            self.hi = a;
        }
        // A value leaving and one entering together: one shift between their positions.
        while self.hi < b && self.lo < a {
            let (old, new) = (self.keys[self.lo], self.keys[self.hi]);
            let p = self.sorted.partition_point(|&k| k < old);
            let q = self.sorted.partition_point(|&k| k < new);
            if q <= p {
                self.sorted.copy_within(q..p, q + 1);
                self.sorted[q] = new;
            } else {
                self.sorted.copy_within(p + 1..q, p);
                self.sorted[q - 1] = new;
            }
            self.lo += 1;
            self.hi += 1;
        }
        while self.hi < b {
            let v = self.keys[self.hi];
            let pos = self.sorted.partition_point(|&k| k < v);
            self.sorted.insert(pos, v);
            self.hi += 1;
        }
        while self.lo < a {
            let v = self.keys[self.lo];
            let pos = self.sorted.partition_point(|&k| k < v);
            self.sorted.remove(pos);
            self.lo += 1;
        }
        f64::from_bits(total_order_key(self.sorted[self.sorted.len() / 2] as u64) as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_matches_selection() {
        // Repeated values, signed zeros and a jump past the previous window.
        let x: Vec<f64> = (0..400).map(|i| if i % 17 == 0 { -0.0 } else { (((i * 7919) % 101) as f64 - 50.0) * 0.5 }).collect();
        let mut m = SlidingMedian::new(&x);
        let mut windows: Vec<(usize, usize)> = (0..150usize).map(|k| (k.saturating_sub(30), (k + 31).min(x.len()))).collect();
        windows.extend([(150, 190), (152, 191), (160, 193), (300, 320), (300, 321), (305, 400)]);
        windows.extend((306..399).map(|a| (a, 400)));
        for (a, b) in windows {
            let mut w = x[a..b].to_vec();
            let mid = w.len() / 2;
            let (_, med, _) = w.select_nth_unstable_by(mid, f64::total_cmp);
            assert_eq!(m.median(a, b).to_bits(), med.to_bits(), "{a}..{b}");
        }
    }

    /// The keys order values as `total_cmp` does (signed zeros, infinities, NaNs of both signs,
    /// subnormals) and give the value back bit for bit.
    #[test]
    fn total_order_keys() {
        let v = [f64::NEG_INFINITY, -1e300, -2.5, -f64::MIN_POSITIVE, -5e-324, -0.0, 0.0, 5e-324, 1.0, 3e8, f64::INFINITY];
        let mut all: Vec<f64> = v.to_vec();
        all.extend([f64::NAN, -f64::NAN]);
        for a in &all {
            assert_eq!(total_order_key(total_order_key(a.to_bits()) as u64) as u64, a.to_bits());
            for b in &all {
                assert_eq!(total_order_key(a.to_bits()).cmp(&total_order_key(b.to_bits())), a.total_cmp(b), "{a} {b}");
            }
        }
        assert!(v.windows(2).all(|w| total_order_key(w[0].to_bits()) < total_order_key(w[1].to_bits())));
    }

    #[test]
    fn matches_direct_scan() {
        let x: Vec<f64> = (0..500).map(|i| ((i as f64) * 0.7).sin() * (i % 13) as f64).collect();
        let mut s = SlidingMinMax::new(&x);
        for k in 0..120usize {
            let a = (k * 3).saturating_sub(40);
            let b = (k * 4 + 5).min(x.len());
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for &v in &x[a.min(b)..b] {
                lo = lo.min(v);
                hi = hi.max(v);
            }
            assert_eq!(s.range(a, b), (lo, hi), "{a}..{b}");
        }
    }
}
