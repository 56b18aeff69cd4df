//! The seed paper's roadside setup in the simulator: a fixed, georeferenced AVIA and a probe
//! vehicle carrying a HORIZON, a ZED-F9P and an MTi-G-710. `facts` holds the file contract
//! (scenario facts and per-frame truth) shared with the daemon and its evaluator.

pub mod facts;

pub use facts::{
    FACTS_FILE, FixedFacts, GeodeticDeg, LivoxFacts, Pose, ProbeFacts, ProbeFrameTruth,
    ScenarioFacts, TRUTH_FILE,
};
