//! The kernel's clock discipline state as `adjtimex(2)` reports it (read-only: modes 0):
//! the clock state (leap-second handling), STA_UNSYNC, maxerror/esterror and the TAI offset.

/// `adjtimex`'s return value: the clock state (include/uapi/linux/timex.h).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KernelState {
    Ok,
    /// A leap second will be inserted at the next UTC midnight.
    InsertPending,
    DeletePending,
    /// Inside the inserted second (23:59:60): CLOCK_REALTIME repeats 23:59:59.
    LeapInProgress,
    LeapDone,
    /// Not synchronised.
    Error,
    Unknown(i32),
}

impl KernelState {
    pub fn from_raw(v: i32) -> Self {
        match v {
            0 => Self::Ok,
            1 => Self::InsertPending,
            2 => Self::DeletePending,
            3 => Self::LeapInProgress,
            4 => Self::LeapDone,
            5 => Self::Error,
            other => Self::Unknown(other),
        }
    }
}

/// `struct timex.status` bit: the clock is not synchronised (timex.h).
const STA_UNSYNC: i32 = 0x0040;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KernelClock {
    pub state: KernelState,
    pub status: i32,
    /// Maximum error, microseconds (grows 500 ppm while nobody disciplines the clock).
    pub maxerror_us: i64,
    /// Estimated error, microseconds.
    pub esterror_us: i64,
    /// TAI - UTC as set by chrony/ptp4l; 0 when nobody set it.
    pub tai_offset_s: i32,
}

impl KernelClock {
    pub fn from_timex(
        state: i32,
        status: i32,
        maxerror_us: i64,
        esterror_us: i64,
        tai_offset_s: i32,
    ) -> Self {
        Self {
            state: KernelState::from_raw(state),
            status,
            maxerror_us,
            esterror_us,
            tai_offset_s,
        }
    }

    pub fn is_synchronised(&self) -> bool {
        self.status & STA_UNSYNC == 0 && self.state != KernelState::Error
    }

    /// One sigma from the kernel's own figures: esterror when the discipline sets it, else
    /// a third of maxerror (a bound); 0 when neither is kept (phc2sys zeroes maxerror).
    pub fn sigma_ns(&self) -> i64 {
        if self.esterror_us > 0 {
            self.esterror_us.saturating_mul(1_000)
        } else {
            self.maxerror_us.max(0).saturating_mul(1_000) / 3
        }
    }

    /// Reads the running kernel's state; `None` where the call fails.
    pub fn read() -> Option<Self> {
        // SAFETY: timex is plain old data (all-zero is valid, modes = 0 asks for a read
        // only, no privilege needed); adjtimex writes only into the struct we own.
        let (ret, tx) = unsafe {
            let mut tx: libc::timex = std::mem::zeroed();
            tx.modes = 0;
            (libc::adjtimex(&mut tx), tx)
        };
        if ret < 0 {
            return None;
        }
        // c_long is i32 on 32-bit targets, so the conversions are not useless everywhere.
        #[allow(clippy::useless_conversion)]
        Some(Self::from_timex(
            ret,
            tx.status,
            i64::from(tx.maxerror),
            i64::from(tx.esterror),
            tx.tai,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_and_sigma() {
        let k = KernelClock::from_timex(1, 0x2011, 300, 0, 37);
        assert_eq!(k.state, KernelState::InsertPending);
        assert!(k.is_synchronised());
        assert_eq!(k.sigma_ns(), 100_000);
        let u = KernelClock::from_timex(9, 0x0040, 0, 0, 0);
        assert_eq!(u.state, KernelState::Unknown(9));
        assert!(!u.is_synchronised());
        assert!(!KernelClock::from_timex(5, 0, 0, 0, 0).is_synchronised());
    }

    /// The real call answers on Linux (the machine's state, whatever it is, is readable).
    #[test]
    fn reads_this_kernel() {
        let k = KernelClock::read().expect("adjtimex(modes = 0) works unprivileged");
        assert!(k.maxerror_us >= 0);
    }
}
