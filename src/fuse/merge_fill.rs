//! Merge and fill in one pass over the output: each row is filled as soon as the row below
//! it is merged, while the three rows are in cache. The pass is compiled twice, for baseline
//! x86-64 and for AVX2 (picked at run time), with the same IEEE operations in both.

use super::OrganizedMerger;
use crate::fuse::fill::{Channels, FillConfig, FillStats, Rule};
use crate::fuse::fill_rows::fill_row;
use crate::fuse::frame::FusedFrame;
use crate::fuse::merge::MergeError;
use crate::fuse::sync::SyncedSet;
use crate::time::Timestamp;

/// Instruction set the fused pass runs with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Isa {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Isa {
    pub(super) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Isa::Avx2;
        }
        Isa::Baseline
    }
}

impl OrganizedMerger {
    /// [`Self::merge_into`] followed by `fill`, with the same result bit for bit, in one
    /// pass (the way the processing loop runs it). On error `out` is left unchanged.
    pub fn merge_fill_into(
        &self,
        set: &SyncedSet,
        out: &mut FusedFrame,
        fill: &FillConfig,
    ) -> Result<FillStats, MergeError> {
        self.run(set, out, fill.rule())
    }

    pub(super) fn run(
        &self,
        set: &SyncedSet,
        out: &mut FusedFrame,
        rule: Option<Rule>,
    ) -> Result<FillStats, MergeError> {
        let reference = self.prepare(set, out)?;
        let mut stats = FillStats::default();
        match self.isa {
            Isa::Baseline => self.rows_baseline(set, reference, rule, out, &mut stats),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx2` is only chosen when the running CPU has AVX2 (`Isa::detect`).
            Isa::Avx2 => unsafe { self.rows_avx2(set, reference, rule, out, &mut stats) },
        }
        Ok(stats)
    }

    fn rows_baseline(
        &self,
        set: &SyncedSet,
        reference: Timestamp,
        rule: Option<Rule>,
        out: &mut FusedFrame,
        stats: &mut FillStats,
    ) {
        self.rows(set, reference, rule, out, stats);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn rows_avx2(
        &self,
        set: &SyncedSet,
        reference: Timestamp,
        rule: Option<Rule>,
        out: &mut FusedFrame,
        stats: &mut FillStats,
    ) {
        self.rows(set, reference, rule, out, stats);
    }

    /// `prepare` has checked the set and sized `out`.
    #[inline(always)]
    fn rows(
        &self,
        set: &SyncedSet,
        reference: Timestamp,
        rule: Option<Rule>,
        out: &mut FusedFrame,
        stats: &mut FillStats,
    ) {
        let h = self.height();
        for row in 0..h {
            self.merge_row(set, reference, row, out);
            if let Some(rule) = rule
                && row > 0
            {
                self.fill_row(set, row - 1, rule, out, stats);
            }
        }
        if let Some(rule) = rule
            && h > 0
        {
            self.fill_row(set, h - 1, rule, out, stats);
        }
    }

    /// Fills `row` once the rows around it are merged; rows of a missing sensor stay empty.
    #[inline(always)]
    fn fill_row(
        &self,
        set: &SyncedSet,
        row: usize,
        rule: Rule,
        out: &mut FusedFrame,
        stats: &mut FillStats,
    ) {
        let present = self
            .rows
            .get(row)
            .and_then(|&(index, _)| set.scans.get(index))
            .is_some_and(Option::is_some);
        if present {
            let (h, w) = (self.height(), self.width);
            fill_row(&mut Channels::of(out), row, h, w, rule, stats);
        }
    }
}

#[cfg(test)]
#[path = "merge_fill_tests.rs"]
mod tests;
