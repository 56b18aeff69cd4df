//! Shared helpers: run a simulation, decode one sensor's packets with the real driver.
#![allow(dead_code)]

use twinfuse_ouster::{FrameAssembler, LidarFrame, SensorInfo};
use twinfuse_sim::ouster::ReturnModel;
use twinfuse_sim::{SensorConfig, SimConfig, SimPacket, Simulation};

/// The demo configuration with every sensor noise-free.
pub fn noiseless_demo() -> SimConfig {
    let mut c = SimConfig::dual_os1_32_demo();
    for s in &mut c.sensors {
        let SensorConfig::Ouster(o) = s;
        o.returns = ReturnModel::noiseless();
    }
    c
}

pub fn ouster_mut(c: &mut SimConfig, i: usize) -> &mut twinfuse_sim::ouster::OusterConfig {
    let SensorConfig::Ouster(o) = &mut c.sensors[i];
    o
}

pub fn collect(sim: &Simulation) -> Vec<SimPacket> {
    sim.packets().map(|p| p.unwrap()).collect()
}

/// Metadata as the daemon would read it: through the JSON text.
pub fn info(sim: &Simulation, sensor: usize) -> SensorInfo {
    SensorInfo::from_json(&sim.sensor(sensor).unwrap().metadata_json().unwrap()).unwrap()
}

/// All frames of `sensor` decoded by the driver's assembler, plus the assembler.
pub fn decode(
    sim: &Simulation,
    packets: &[SimPacket],
    sensor: usize,
) -> (Vec<LidarFrame>, FrameAssembler) {
    let mut asm = FrameAssembler::new(&info(sim, sensor)).unwrap();
    let mut frames = Vec::new();
    for p in packets.iter().filter(|p| p.sensor == sensor) {
        asm.push(&p.payload).unwrap();
        while let Some(f) = asm.pop_frame() {
            frames.push(f);
        }
    }
    while let Some(f) = asm.flush() {
        frames.push(f);
    }
    (frames, asm)
}
