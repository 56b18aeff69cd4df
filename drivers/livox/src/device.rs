//! Livox SDK 1 device types and their sampling timing (livox_ros_driver product table): the
//! point interval and number of scan lines that give every sample its own time and line.

/// `dev_type` of the broadcast and the LVX device block (livox_def.h `DeviceType`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DeviceType {
    Hub,
    Mid40,
    Tele15,
    Horizon,
    Mid70,
    Avia,
    Unknown(u8),
}

impl From<u8> for DeviceType {
    fn from(v: u8) -> Self {
        match v {
            0 => DeviceType::Hub,
            1 => DeviceType::Mid40,
            2 => DeviceType::Tele15,
            3 => DeviceType::Horizon,
            6 => DeviceType::Mid70,
            7 => DeviceType::Avia,
            v => DeviceType::Unknown(v),
        }
    }
}

impl From<DeviceType> for u8 {
    fn from(d: DeviceType) -> u8 {
        match d {
            DeviceType::Hub => 0,
            DeviceType::Mid40 => 1,
            DeviceType::Tele15 => 2,
            DeviceType::Horizon => 3,
            DeviceType::Mid70 => 6,
            DeviceType::Avia => 7,
            DeviceType::Unknown(v) => v,
        }
    }
}

/// Sample spacing in time and number of scan lines of one device model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PointTiming {
    /// Time between consecutive samples, picoseconds (sub-ns so an estimated step of e.g.
    /// 4 159.79 ns does not drift by a nanosecond per sample).
    pub interval_ps: u64,
    /// Number of lasers scanned in turn; sample i belongs to line `i % lines`.
    pub lines: u8,
}

impl PointTiming {
    /// 240 000 points/s, 6 lines: Tele-15, Horizon, Avia.
    pub const SIX_LINE: PointTiming = PointTiming {
        interval_ps: 4_167_000,
        lines: 6,
    };
    /// 100 000 points/s, 1 line: Mid-40, Mid-70.
    pub const MID: PointTiming = PointTiming {
        interval_ps: 10_000_000,
        lines: 1,
    };

    /// Nominal timing of `device`; `None` for the hub and unknown models (the hub forwards
    /// the LiDARs' packets, their own types apply).
    pub fn nominal(device: DeviceType) -> Option<PointTiming> {
        match device {
            DeviceType::Tele15 | DeviceType::Horizon | DeviceType::Avia => Some(Self::SIX_LINE),
            DeviceType::Mid40 | DeviceType::Mid70 => Some(Self::MID),
            DeviceType::Hub | DeviceType::Unknown(_) => None,
        }
    }

    /// Nominal point interval in whole nanoseconds.
    pub fn interval_ns(&self) -> u64 {
        self.interval_ps / 1000
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table() {
        assert_eq!(
            PointTiming::nominal(DeviceType::Avia)
                .unwrap()
                .interval_ns(),
            4167
        );
        assert_eq!(
            PointTiming::nominal(DeviceType::Mid70)
                .unwrap()
                .interval_ns(),
            10_000
        );
        assert_eq!(PointTiming::nominal(DeviceType::Horizon).unwrap().lines, 6);
        assert_eq!(PointTiming::nominal(DeviceType::Hub), None);
        for v in 0..=255u8 {
            assert_eq!(u8::from(DeviceType::from(v)), v);
        }
    }
}
