//! The merge's row loop, compiled for baseline x86-64 (SSE2), AVX2 and AVX-512, picked at
//! run time. All run the same IEEE operations lane by lane (Rust never fuses a multiply
//! and an add), so the output is the same bit for bit; AVX2 halves the instructions. With
//! AVX-512 the one-pass fill also runs 16 columns at a time (`fill_avx512`).

use std::ops::Range;

use super::OrganizedMerger;
use crate::fuse::fill::{self, FillConfig, FillError, FillStats, Rule};
use crate::fuse::frame::FusedFrame;
use crate::fuse::merge::{MergeError, MergeFillError};
use crate::fuse::sync::SyncedSet;
use crate::time::Timestamp;

/// Instruction set the merge runs with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Isa {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// AVX-512 F, BW and VL (with AVX2).
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Isa {
    pub(super) fn detect() -> Self {
        Self::available().pop().unwrap_or(Isa::Baseline)
    }

    /// Every instruction set this CPU runs, baseline first, best last.
    pub(super) fn available() -> Vec<Self> {
        let mut isas = vec![Isa::Baseline];
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") {
                isas.push(Isa::Avx2);
                if has!("avx512f") && has!("avx512bw") && has!("avx512vl") && has!("popcnt") {
                    isas.push(Isa::Avx512);
                }
            }
        }
        isas
    }
}

impl OrganizedMerger {
    pub(super) fn run(&self, set: &SyncedSet, out: &mut FusedFrame) -> Result<(), MergeError> {
        let reference = self.prepare(set, out)?;
        self.run_rows(set, reference, out);
        Ok(())
    }

    fn run_rows(&self, set: &SyncedSet, reference: Timestamp, out: &mut FusedFrame) {
        match self.isa {
            Isa::Baseline => self.rows_baseline(set, reference, out),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx2` is only chosen when the running CPU has AVX2 (`Isa::detect`).
            Isa::Avx2 => unsafe { self.rows_avx2(set, reference, out) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx512` is only chosen when the running CPU has its features.
            Isa::Avx512 => unsafe { self.rows_avx512(set, reference, out) },
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl,popcnt")]
    fn rows_avx512(&self, set: &SyncedSet, reference: Timestamp, out: &mut FusedFrame) {
        self.rows(set, reference, out);
    }

    pub(super) fn run_filled(
        &self,
        set: &SyncedSet,
        fill: &FillConfig,
        out: &mut FusedFrame,
    ) -> Result<FillStats, MergeFillError> {
        let reference = self.prepare(set, out)?;
        let Some(rule) = fill.rule() else {
            self.run_rows(set, reference, out);
            return Ok(FillStats::default());
        };
        let mut stats = FillStats::default();
        match self.isa {
            Isa::Baseline => self.filled_rows_baseline(set, reference, out, rule, &mut stats),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx2` is only chosen when the running CPU has AVX2 (`Isa::detect`).
            Isa::Avx2 => unsafe { self.filled_rows_avx2(set, reference, out, rule, &mut stats) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx512` is only chosen when the running CPU has its features.
            Isa::Avx512 => unsafe {
                self.filled_rows_avx512(set, reference, out, rule, &mut stats)
            },
        }?;
        Ok(stats)
    }

    fn filled_rows_baseline(
        &self,
        set: &SyncedSet,
        reference: Timestamp,
        out: &mut FusedFrame,
        rule: Rule,
        stats: &mut FillStats,
    ) -> Result<(), FillError> {
        self.filled_rows(set, reference, out, rule, stats, fill::fill_rows)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn filled_rows_avx2(
        &self,
        set: &SyncedSet,
        reference: Timestamp,
        out: &mut FusedFrame,
        rule: Rule,
        stats: &mut FillStats,
    ) -> Result<(), FillError> {
        self.filled_rows(set, reference, out, rule, stats, fill::fill_rows)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl,popcnt")]
    fn filled_rows_avx512(
        &self,
        set: &SyncedSet,
        reference: Timestamp,
        out: &mut FusedFrame,
        rule: Rule,
        stats: &mut FillStats,
    ) -> Result<(), FillError> {
        // SAFETY: this function only runs on CPUs with these features (`Isa::detect`).
        let fill_rows = |f: &mut FusedFrame, rows, rule, stats: &mut FillStats| unsafe {
            crate::fuse::fill_avx512::fill_rows_avx512(f, rows, rule, stats)
        };
        self.filled_rows(set, reference, out, rule, stats, fill_rows)
    }

    /// Row r - 1 is filled as soon as row r is merged: its neighbours are rows r - 2 (merged
    /// and filled, but a fill only reads MEASURED pixels) and r.
    #[inline(always)]
    fn filled_rows(
        &self,
        set: &SyncedSet,
        reference: Timestamp,
        out: &mut FusedFrame,
        rule: Rule,
        stats: &mut FillStats,
        fill_rows: impl Fn(&mut FusedFrame, Range<usize>, Rule, &mut FillStats) -> Result<(), FillError>,
    ) -> Result<(), FillError> {
        let h = self.height();
        for row in 0..h {
            self.merge_row(set, reference, row, out);
            if row > 0 {
                fill_rows(out, row - 1..row, rule, stats)?;
            }
        }
        fill_rows(out, h.saturating_sub(1)..h, rule, stats)
    }

    fn rows_baseline(&self, set: &SyncedSet, reference: Timestamp, out: &mut FusedFrame) {
        self.rows(set, reference, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn rows_avx2(&self, set: &SyncedSet, reference: Timestamp, out: &mut FusedFrame) {
        self.rows(set, reference, out);
    }

    /// `prepare` has checked the set and sized `out`. Everything below is `inline(always)`
    /// so that it is compiled with the caller's instruction set.
    #[inline(always)]
    fn rows(&self, set: &SyncedSet, reference: Timestamp, out: &mut FusedFrame) {
        for row in 0..self.height() {
            self.merge_row(set, reference, row, out);
        }
    }
}

#[cfg(test)]
#[path = "merge_isa_tests.rs"]
mod tests;

#[cfg(test)]
#[path = "merge_fill_tests.rs"]
mod fill_tests;
