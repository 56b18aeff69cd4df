//! Fusion stages of the processing loop: frame synchronisation, organized merge and NaN fill.
//! Call order per loop tick: [`sync::FrameSync::poll`] -> [`merge::OrganizedMerger::merge_into`]
//! -> [`fill::FillConfig::apply`]; [`synthetic`] builds known scenes for tests and benches.

pub mod fill;
mod fill_avx512;
pub mod frame;
pub mod merge;
pub mod sync;
pub mod synthetic;
