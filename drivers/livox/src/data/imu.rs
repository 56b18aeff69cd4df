//! IMU packets (data type 6, 200 Hz from device port 60003): one gyro + accelerometer sample.

use super::DataPacket;
use crate::error::PacketError;

/// Standard gravity, m/s^2, to turn the device's g into SI.
pub const STANDARD_GRAVITY: f32 = 9.806_65;

/// One IMU sample as sent: rad/s and g.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImuSample {
    pub gyro_rad_s: [f32; 3],
    pub accel_g: [f32; 3],
}

impl ImuSample {
    pub const LEN: usize = 24;

    pub fn accel_m_s2(&self) -> [f32; 3] {
        self.accel_g.map(|a| a * STANDARD_GRAVITY)
    }

    pub(crate) fn read(b: &[u8]) -> ImuSample {
        let f = |i: usize| f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        ImuSample {
            gyro_rad_s: [f(0), f(4), f(8)],
            accel_g: [f(12), f(16), f(20)],
        }
    }

    pub(crate) fn write(&self, b: &mut [u8]) {
        for (i, v) in self.gyro_rad_s.iter().chain(&self.accel_g).enumerate() {
            b[4 * i..4 * i + 4].copy_from_slice(&v.to_le_bytes());
        }
    }
}

impl<T: AsRef<[u8]>> DataPacket<T> {
    /// The sample of an IMU packet; errors as `check_samples`, `WrongKind` for points.
    pub fn imu(&self) -> Result<ImuSample, PacketError> {
        if !self.data_type().is_imu() {
            return Err(PacketError::WrongKind {
                found: self.data_type().into(),
                expected: "IMU (6)",
            });
        }
        self.check_samples()?;
        Ok(ImuSample::read(self.payload()))
    }
}
