//! One Xsens MTi inside [`super::serial_source::SerialInput`]: the driver's `Decoder`, the
//! `Startup` machine that sets the output configuration, and `XsensNav` making records.

use std::time::Duration;

use twinfuse_xsens::{
    Decoder, FramingError, FramingStats, Inventory, Output, OutputConfiguration, OutputSetting,
    Startup, StartupPolicy, xdi::DataId,
};

use crate::config::SerialDeviceConfig;
use crate::nav::NavRecord;
use crate::nav::xsens::XsensNav;
use crate::time::Timestamp;

use super::serial_source::{DeviceLog, SerialSetupError};

pub(super) struct XsensDevice {
    decoder: Decoder,
    /// Stream offset of the first byte this decoder saw (a reconnect starts a new one).
    base_offset: u64,
    pub(super) nav: XsensNav,
    outputs: Option<OutputConfiguration>,
    policy: StartupPolicy,
    startup: Option<Startup>,
    host_sigma_ns: i64,
}

pub(super) fn outputs_of(
    index: usize,
    d: &SerialDeviceConfig,
) -> Result<Option<OutputConfiguration>, SerialSetupError> {
    let Some(list) = d.configure.as_ref().and_then(|c| c.outputs.as_ref()) else {
        return Ok(None);
    };
    // Validation bounded both to 16 bits.
    let settings: Vec<OutputSetting> = list
        .iter()
        .map(|[id, rate]| OutputSetting {
            id: DataId(*id as u16),
            rate_hz: *rate as u16,
        })
        .collect();
    OutputConfiguration::new(&settings)
        .map(Some)
        .map_err(|e| SerialSetupError::Config {
            index,
            message: e.to_string(),
        })
}

/// The driver's timing unless the config sets attempts or the per-send timeout.
fn policy_of(d: &SerialDeviceConfig) -> StartupPolicy {
    let mut p = StartupPolicy::default();
    if let Some(c) = &d.configure {
        if let Some(a) = c.attempts {
            p.attempts = u32::from(a);
        }
        if let Some(ms) = c.timeout_ms {
            p.timeout = Duration::from_millis(u64::from(ms));
        }
    }
    p
}

impl XsensDevice {
    pub(super) fn new(
        index: usize,
        d: &SerialDeviceConfig,
        host_sigma_ns: i64,
    ) -> Result<Self, SerialSetupError> {
        let mounting = d.extrinsic.unwrap_or_default().vehicle_t_sensor().rotation;
        Ok(Self {
            decoder: Decoder::new(),
            base_offset: 0,
            nav: XsensNav::new(&d.name, mounting, host_sigma_ns),
            outputs: outputs_of(index, d)?,
            policy: policy_of(d),
            startup: None,
            host_sigma_ns,
        })
    }

    pub(super) fn inventory(&self) -> &Inventory {
        self.decoder.inventory()
    }

    pub(super) fn framing(&self) -> FramingStats {
        *self.decoder.framing()
    }

    pub(super) fn start(&mut self, log: &mut DeviceLog<'_>, now: Duration) {
        // Every run ends counted, ok or failed: one cut short by a reconnect failed.
        if let Some(s) = self.startup.take() {
            log.config_failed(format_args!(
                "Xsens start-up interrupted at {:?} by a new connection",
                s.step()
            ));
        }
        if let Some(outputs) = self.outputs {
            tracing::info!(device = %log.name, "configuring the outputs: GoToConfig, ReqDID, SetOutputConfiguration, GoToMeasurement");
            self.startup = Some(Startup::new(outputs, self.policy, now));
        }
    }

    /// A new connection at stream byte `offset`: a message cut by the disconnect is
    /// dropped (counted), the decoder and the counter mapping start afresh.
    pub(super) fn reconnect(&mut self, offset: u64, log: &mut DeviceLog<'_>) {
        let mut partial = 0;
        self.decoder.finish(0, |o| {
            if matches!(o, Output::Framing(FramingError::Truncated { .. })) {
                partial += 1;
            }
        });
        log.stats.dropped_partial += partial;
        self.decoder = Decoder::new();
        self.base_offset = offset;
        self.nav.reset_clock(self.host_sigma_ns);
    }

    pub(super) fn set_base(&mut self, offset: u64) {
        self.base_offset = offset;
    }

    pub(super) fn push(
        &mut self,
        bytes: &[u8],
        host_rx: Option<Timestamp>,
        now: Duration,
        log: &mut DeviceLog<'_>,
        accept: &mut impl FnMut(NavRecord),
    ) {
        let Self {
            decoder,
            base_offset,
            nav,
            startup,
            ..
        } = self;
        let base = *base_offset;
        let rx_ns = host_rx.map_or(0, Timestamp::ns);
        decoder.push(bytes, rx_ns, |out| match out {
            Output::Data { sample, .. } => nav.records(sample, host_rx, accept),
            Output::PartialData {
                offset,
                payload_offset,
                sample,
                error,
            } => {
                log.stats.data_errors += 1;
                let at = base + offset;
                log.error(
                    at,
                    format_args!(
                        "MTData2 at stream byte {at}: {error} (payload starts at byte {})",
                        at + payload_offset as u64
                    ),
                );
                nav.records(sample, host_rx, accept);
            }
            Output::Reply { reply, .. } => {
                if let Some(s) = startup.as_mut() {
                    s.handle_reply(reply, now);
                }
            }
            Output::Other {
                offset,
                frame,
                error: Some(e),
            } => {
                log.stats.message_errors += 1;
                let at = base + offset;
                log.error(
                    at,
                    format_args!("{:?} at stream byte {at}: {e}", frame.mid()),
                );
            }
            Output::Other { .. } => {}
            Output::Framing(e) => {
                log.stats.framing_errors += 1;
                framing_error(base, e, log);
            }
        });
        self.check_startup(log);
    }

    /// End of input: a message cut short and trailing noise are reported.
    pub(super) fn finish(&mut self, log: &mut DeviceLog<'_>) {
        let base = self.base_offset;
        self.decoder.finish(0, |o| {
            if let Output::Framing(e) = o {
                log.stats.framing_errors += 1;
                framing_error(base, e, log);
            }
        });
    }

    pub(super) fn poll_transmit(&mut self) -> Option<Vec<u8>> {
        self.startup
            .as_mut()
            .and_then(|s| s.poll_transmit())
            .map(<[u8]>::to_vec)
    }

    pub(super) fn poll_timeout(&self) -> Option<Duration> {
        self.startup.as_ref().and_then(Startup::poll_timeout)
    }

    pub(super) fn handle_timeout(&mut self, now: Duration, log: &mut DeviceLog<'_>) {
        if let Some(s) = &mut self.startup {
            s.handle_timeout(now);
        }
        self.check_startup(log);
    }

    fn check_startup(&mut self, log: &mut DeviceLog<'_>) {
        let Some(s) = &self.startup else {
            return;
        };
        match s.outcome() {
            None => return,
            Some(Ok(r)) => {
                log.stats.configured_ok += 1;
                tracing::info!(device = %log.name, device_id = ?r.device_id, outputs = r.applied.settings().len(), sends = r.sends, "device configured");
            }
            Some(Err(e)) => log.config_failed(format_args!("Xsens start-up: {e}")),
        }
        self.startup = None;
    }
}

/// The driver counts from this connection's first byte, the stream from the first byte
/// ever read: after a reconnect the two differ, and both are named.
fn framing_error(base: u64, e: FramingError, log: &mut DeviceLog<'_>) {
    let at = base + e.offset();
    if base == 0 {
        log.error(at, e);
    } else {
        log.error(
            at,
            format_args!("{e} (connection offset; stream byte {at})"),
        );
    }
}
