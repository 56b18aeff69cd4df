//! The merge's row loop, compiled twice: for baseline x86-64 (SSE2) and for AVX2, picked at
//! run time. Both run the same IEEE operations lane by lane (Rust never fuses a multiply
//! and an add), so the output is the same bit for bit; AVX2 halves the instructions.

use super::OrganizedMerger;
use crate::fuse::frame::FusedFrame;
use crate::fuse::merge::MergeError;
use crate::fuse::sync::SyncedSet;
use crate::time::Timestamp;

/// Instruction set the merge runs with.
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
    pub(super) fn run(&self, set: &SyncedSet, out: &mut FusedFrame) -> Result<(), MergeError> {
        let reference = self.prepare(set, out)?;
        match self.isa {
            Isa::Baseline => self.rows_baseline(set, reference, out),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx2` is only chosen when the running CPU has AVX2 (`Isa::detect`).
            Isa::Avx2 => unsafe { self.rows_avx2(set, reference, out) },
        }
        Ok(())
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
