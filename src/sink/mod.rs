//! Sinks: where fused frames and scans leave the daemon (PCD, NPY, PNG files).
