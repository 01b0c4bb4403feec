//! Value statistics of an input in one streaming pass: range, an adaptive histogram and
//! percentiles read from it (what `przsweep info` shows to help choose a transfer function).
//!
//! The histogram has at most [`FINE_BINS`] bins of a power-of-two width `w`; bin `b` holds the
//! values in `[b w, (b + 1) w)`. It starts at `w = 1` for integer samples (so integer data
//! spanning fewer than `FINE_BINS` values is counted exactly) and `w = 2^-24` for floats, and
//! doubles `w` (merging bin pairs) whenever a value falls outside the span it can cover. A
//! percentile is then exact to within one bin width.

use super::SliceSource;
use crate::Result;

/// Most fine bins kept.
pub const FINE_BINS: i64 = 4096;

/// Streaming statistics of a volume's samples.
#[derive(Debug, Clone, PartialEq)]
pub struct ValueStats {
    /// Samples seen.
    pub count: u64,
    /// Smallest sample.
    pub min: f64,
    /// Largest sample.
    pub max: f64,
    /// Bin width (a power of two).
    width: f64,
    /// Index of the first bin of `counts`.
    base: i64,
    /// Counts of bins `base ..`.
    counts: Vec<u64>,
}

impl ValueStats {
    /// Empty statistics; `integer` selects the starting bin width (module doc).
    pub fn new(integer: bool) -> ValueStats {
        ValueStats {
            count: 0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            width: if integer { 1.0 } else { 2f64.powi(-24) },
            base: 0,
            counts: Vec::new(),
        }
    }

    /// Reads every slice of `source` once and gathers its statistics.
    pub fn of_source(source: &mut dyn SliceSource) -> Result<ValueStats> {
        let info = source.info().clone();
        let mut stats = ValueStats::new(!info.dtype.is_float());
        let mut buf = vec![0u8; info.slice_bytes()];
        let n = info.dtype.size();
        for _ in 0..info.dims[2] {
            source.read_slice(&mut buf)?;
            for c in buf.chunks_exact(n) {
                stats.add(info.dtype.decode_le_f64(c));
            }
        }
        Ok(stats)
    }

    /// Adds one (finite) value.
    pub fn add(&mut self, v: f64) {
        self.count += 1;
        self.min = self.min.min(v);
        self.max = self.max.max(v);
        loop {
            let b = (v / self.width).floor() as i64;
            if self.counts.is_empty() {
                self.base = b;
                self.counts.push(1);
                return;
            }
            let lo = self.base.min(b);
            let hi = (self.base + self.counts.len() as i64 - 1).max(b);
            if hi - lo < FINE_BINS {
                if lo < self.base {
                    let shift = (self.base - lo) as usize;
                    self.counts.splice(0..0, std::iter::repeat_n(0, shift));
                    self.base = lo;
                }
                let at = (b - self.base) as usize;
                if at >= self.counts.len() {
                    self.counts.resize(at + 1, 0);
                }
                self.counts[at] += 1;
                return;
            }
            self.widen();
        }
    }

    /// Doubles the bin width, merging bin pairs (bin `b` goes to `floor(b / 2)`).
    fn widen(&mut self) {
        let new_base = self.base.div_euclid(2);
        let last = (self.base + self.counts.len() as i64 - 1).div_euclid(2);
        let mut merged = vec![0u64; (last - new_base + 1) as usize];
        for (i, &c) in self.counts.iter().enumerate() {
            merged[((self.base + i as i64).div_euclid(2) - new_base) as usize] += c;
        }
        self.base = new_base;
        self.counts = merged;
        self.width *= 2.0;
    }

    /// The bin width: percentiles are exact to within it.
    pub fn resolution(&self) -> f64 {
        self.width
    }

    /// The value below which a fraction `p` (0..=1) of the samples lie: the lower edge of
    /// the bin where the cumulative count reaches `p * count`, clamped to the value range.
    pub fn percentile(&self, p: f64) -> f64 {
        if self.count == 0 {
            return f64::NAN;
        }
        let target = (p.clamp(0.0, 1.0) * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= target {
                let edge = (self.base + i as i64) as f64 * self.width;
                return edge.clamp(self.min, self.max);
            }
        }
        self.max
    }

    /// `n` equal bins over `[min, max]`: `(lower edge, count)` each, from the fine bins (each
    /// fine bin counted where its lower edge falls).
    pub fn coarse(&self, n: usize) -> Vec<(f64, u64)> {
        let span = self.max - self.min;
        let mut out: Vec<(f64, u64)> = (0..n)
            .map(|k| (self.min + span * k as f64 / n as f64, 0))
            .collect();
        if self.count == 0 || n == 0 {
            return out;
        }
        for (i, &c) in self.counts.iter().enumerate() {
            let edge = ((self.base + i as i64) as f64 * self.width).max(self.min);
            let k = if span > 0.0 {
                (((edge - self.min) / span * n as f64) as usize).min(n - 1)
            } else {
                0
            };
            out[k].1 += c;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_percentiles_are_exact_on_a_small_range() {
        let mut s = ValueStats::new(true);
        // 0..=999 once each, in a scrambled order, and -5.
        for i in 0..1000u64 {
            s.add(((i * 7919) % 1000) as f64);
        }
        s.add(-5.0);
        assert_eq!((s.count, s.min, s.max), (1001, -5.0, 999.0));
        assert_eq!(s.resolution(), 1.0);
        // Sorted: -5, 0, 1, ... 999; the k-th smallest (1-based) is k - 2 for k >= 2.
        assert_eq!(s.percentile(0.5), 499.0);
        assert_eq!(s.percentile(0.0), -5.0);
        assert_eq!(s.percentile(1.0), 999.0);
        assert_eq!(s.percentile(0.1), 99.0);
    }

    #[test]
    fn wide_float_ranges_widen_and_stay_within_one_bin() {
        let mut s = ValueStats::new(false);
        let values: Vec<f64> = (0..20_000)
            .map(|i| ((i * 37) % 20_000) as f64 * 0.37 - 1000.0)
            .collect();
        for &v in &values {
            s.add(v);
        }
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        for p in [0.01, 0.25, 0.5, 0.9, 0.99] {
            let exact = sorted[((p * sorted.len() as f64).ceil() as usize).max(1) - 1];
            let got = s.percentile(p);
            assert!(
                (got - exact).abs() <= s.resolution(),
                "p{p}: {got} vs {exact}"
            );
        }
        assert!(s.resolution() < 8.0 && s.resolution() > 1.0);
        let coarse = s.coarse(10);
        assert_eq!(coarse.iter().map(|c| c.1).sum::<u64>(), 20_000);
        // Uniform data: every coarse bin holds about a tenth.
        assert!(
            coarse.iter().all(|c| (1800..=2200).contains(&c.1)),
            "{coarse:?}"
        );
    }
}
