//! Fusion stages of the processing loop: frame synchronisation, organized merge and NaN fill.

pub mod frame;
