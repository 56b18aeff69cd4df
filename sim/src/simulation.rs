//! A configured run: builds the world and sensor models from a [`SimConfig`], merges their
//! packet streams in host arrival order (lazily) and answers ground-truth queries.

use crate::SimError;
use crate::config::{SceneConfig, SensorConfig, SimConfig};
use crate::ouster::{OusterSim, RayTruth};
use crate::scene::Scene;
use crate::sensor::{SensorModel, SimPacket, World};
use crate::truth::{ObjectPose, ObjectTruth, Truth};

pub struct Simulation {
    config: SimConfig,
    world: World,
    sensors: Vec<Box<dyn SensorModel>>,
    duration_s: f64,
}

impl Simulation {
    /// Validates the configuration and prepares a run of `duration_s` seconds of true time.
    pub fn new(config: SimConfig, duration_s: f64) -> Result<Self, SimError> {
        if !(duration_s.is_finite() && duration_s >= 0.0) {
            return Err(SimError::Config {
                key: "duration_s".into(),
                reason: format!("{duration_s} is not a non-negative duration"),
            });
        }
        if config.sensors.is_empty() {
            return Err(SimError::Config {
                key: "sensors".into(),
                reason: "no sensors configured".into(),
            });
        }
        let scene = match config.scene {
            SceneConfig::Street => Scene::street(),
        };
        let world = World {
            scene,
            trajectory: config.trajectory.clone(),
            start_tai_ns: config.start_tai_ns,
            host_clock_offset_ns: config.host_clock_offset_ns,
            network: config.network,
            seed: config.seed,
        };
        let mut sensors: Vec<Box<dyn SensorModel>> = Vec::new();
        for s in &config.sensors {
            match s {
                SensorConfig::Ouster(o) => sensors.push(Box::new(OusterSim::new(o.clone())?)),
            }
        }
        Ok(Self {
            config,
            world,
            sensors,
            duration_s,
        })
    }

    pub fn config(&self) -> &SimConfig {
        &self.config
    }
    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }
    pub fn sensors(&self) -> &[Box<dyn SensorModel>] {
        &self.sensors
    }
    pub fn sensor(&self, index: usize) -> Option<&dyn SensorModel> {
        self.sensors.get(index).map(|s| s.as_ref())
    }
    pub fn ouster(&self, index: usize) -> Option<&OusterSim> {
        self.sensors.get(index).and_then(|s| s.as_ouster())
    }

    /// All sensors' packets merged by host arrival time (ties: lower sensor index first).
    pub fn packets(&self) -> Packets<'_> {
        let streams: Vec<_> = self
            .sensors
            .iter()
            .enumerate()
            .map(|(i, s)| s.packets(&self.world, i, self.duration_s))
            .collect();
        Packets {
            heads: streams.iter().map(|_| None).collect(),
            streams,
            primed: false,
            done: false,
        }
    }

    /// Ground truth of the whole run (computed analytically; no ray casting).
    pub fn truth(&self) -> Truth {
        let sensors: Vec<_> = self
            .sensors
            .iter()
            .map(|s| s.truth(&self.world, self.duration_s))
            .collect();
        let period = sensors
            .iter()
            .filter(|s| s.fps > 0.0)
            .map(|s| 1.0 / s.fps)
            .fold(f64::INFINITY, f64::min);
        let period = if period.is_finite() { period } else { 0.1 };
        let n = (self.duration_s / period).floor() as usize + 1;
        let times: Vec<f64> = (0..n).map(|i| i as f64 * period).collect();
        let objects = self
            .world
            .scene
            .movers()
            .iter()
            .map(|m| ObjectTruth {
                id: m.id,
                class: m.class,
                half: m.body.half,
                z: m.body.z,
                poses: times
                    .iter()
                    .map(|&t_s| ObjectPose {
                        t_s,
                        pose: m.body.path.pose(t_s),
                    })
                    .collect(),
            })
            .collect();
        Truth {
            start_tai_ns: self.world.start_tai_ns,
            host_clock_offset_ns: self.world.host_clock_offset_ns,
            duration_s: self.duration_s,
            seed: self.world.seed,
            trajectory: self.world.trajectory.clone(),
            sample_period_s: period,
            vehicle: times
                .iter()
                .map(|&t| self.world.trajectory.pose(t))
                .collect(),
            objects,
            sensors,
        }
    }

    /// Exact ray of pixel (`row`, `measurement_id`) of Ouster sensor `sensor` in the vehicle
    /// frame and its noise-free range at true time `t_s`. `None` for a non-Ouster sensor
    /// or an out-of-range row or column.
    pub fn ray_truth(
        &self,
        sensor: usize,
        row: usize,
        measurement_id: u16,
        t_s: f64,
    ) -> Option<RayTruth> {
        self.ouster(sensor)?
            .ray_truth(&self.world, row, measurement_id, t_s)
    }
}

/// Lazy k-way merge of the sensors' streams; holds one pending packet per sensor.
pub struct Packets<'a> {
    streams: Vec<Box<dyn Iterator<Item = Result<SimPacket, SimError>> + Send + 'a>>,
    heads: Vec<Option<SimPacket>>,
    primed: bool,
    done: bool,
}

impl Packets<'_> {
    fn refill(&mut self, i: usize) -> Result<(), SimError> {
        self.heads[i] = self.streams[i].next().transpose()?;
        Ok(())
    }
}

impl Iterator for Packets<'_> {
    type Item = Result<SimPacket, SimError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        if !self.primed {
            self.primed = true;
            for i in 0..self.streams.len() {
                if let Err(e) = self.refill(i) {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
        let next = self
            .heads
            .iter()
            .enumerate()
            .filter_map(|(i, h)| h.as_ref().map(|p| (p.host_time_ns, i)))
            .min()?;
        let pkt = self.heads[next.1].take();
        if let Err(e) = self.refill(next.1) {
            self.done = true;
            return Some(Err(e));
        }
        pkt.map(Ok)
    }
}
