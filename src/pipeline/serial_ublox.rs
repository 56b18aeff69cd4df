//! One u-blox receiver inside [`super::serial_source::SerialInput`]: the driver's
//! `GnssDecoder` (UBX/NMEA/RTCM3 demux and typed UBX), the `Configurator` that sends the
//! rover CFG-VALSETs at start and checks each ACK, and `UbloxNav` making fixes.

use std::time::Duration;

use twinfuse_ubx::msg::TimeRefGnss;
use twinfuse_ubx::{
    Configurator, DecodeError, FailReason, FrameErrorKind, GnssDecoder, KeyFailure, Layers,
    Message, Outcome, OutputMessage, Port, RoverConfig, StreamStats, TimTp,
};

use crate::time::gps::tim_tp_pulse;
use crate::time::{PulseLabel, Timestamp, with_active};

use crate::config::{SerialConfigure, SerialDeviceConfig};
use crate::nav::NavRecord;
use crate::nav::ublox::UbloxNav;

use super::serial_source::{DeviceLog, SerialSetupError};

/// Per CFG-VALSET: u-blox answer within about a second.
const CONFIG_TIMEOUT: Duration = Duration::from_secs(1);
const CONFIG_ATTEMPTS: u8 = 3;

/// A refused or unanswered key for reports: its name and the id u-blox documents.
fn key_name(k: &KeyFailure) -> String {
    format!("{:?} ({:#010x})", k.key, k.key_id)
}

pub(super) struct UbloxDevice {
    decoder: GnssDecoder,
    base_offset: u64,
    pub(super) nav: UbloxNav,
    rover: Option<RoverConfig>,
    timeout: Duration,
    attempts: u8,
    configurator: Option<Configurator>,
    /// Receive time of the chunk being decoded (`None` in raw-log replay).
    host_rx: Option<Timestamp>,
    pulse_labels: Vec<PulseLabel>,
}

fn message_of(name: &str) -> Option<OutputMessage> {
    use OutputMessage::*;
    Some(match name {
        "nav_pvt" => NavPvt,
        "nav_hpposllh" => NavHpPosLlh,
        "nav_timeutc" => NavTimeUtc,
        "nav_timels" => NavTimeLs,
        "nav_cov" => NavCov,
        "nav_relposned" => NavRelPosNed,
        "nav_eoe" => NavEoe,
        "tim_tp" => TimTp,
        _ => return None,
    })
}

/// The TAI time of the edge a TIM-TP announces, its quantisation error added; `None` when
/// the pulse is not locked to GNSS or counts on a time base other than GPS or UTC.
fn pulse_of(tp: &TimTp) -> Option<Timestamp> {
    if tp.tp_not_locked() || (!tp.time_base_utc() && tp.time_ref_gnss() != TimeRefGnss::Gps) {
        return None;
    }
    let nominal = with_active(|leap| {
        tim_tp_pulse(tp.week, tp.tow_ms, tp.tow_sub_ms, tp.time_base_utc(), leap)
    })
    .ok()?;
    let q_err_ns = if tp.q_err_invalid() {
        0
    } else {
        i64::from(tp.q_err_ps) / 1000
    };
    Some(nominal.saturating_add_ns(q_err_ns))
}

/// The rover setup the config asks for: the driver's ZED-F9P defaults with the keys given.
pub(super) fn rover_of(c: &SerialConfigure) -> RoverConfig {
    let port = match c.port.as_deref() {
        Some("uart2") => Port::Uart2,
        Some("usb") => Port::Usb,
        _ => Port::Uart1,
    };
    let mut rover = RoverConfig::zed_f9p_rover(port);
    if let Some(ms) = c.rate_ms {
        rover.meas_period_ms = ms;
    }
    if let Some(names) = &c.messages {
        // Validation accepted only known names; anything else is not sent.
        rover.messages = names
            .iter()
            .filter_map(|n| message_of(n))
            .map(|m| (m, 1))
            .collect();
    }
    if let Some(nmea) = c.nmea_out {
        rover.output.nmea = nmea;
    }
    if let Some(rtcm) = c.rtcm_in {
        rover.input.rtcm3 = rtcm;
    }
    rover.layers = Layers::RAM;
    rover
}

impl UbloxDevice {
    pub(super) fn new(index: usize, d: &SerialDeviceConfig) -> Result<Self, SerialSetupError> {
        let rover = d.configure.as_ref().map(rover_of);
        if let Some(r) = &rover {
            r.items().map_err(|e| SerialSetupError::Config {
                index,
                message: e.to_string(),
            })?;
        }
        Ok(Self {
            decoder: GnssDecoder::new(),
            base_offset: 0,
            nav: UbloxNav::new(&d.name),
            rover,
            timeout: d
                .configure
                .as_ref()
                .and_then(|c| c.timeout_ms)
                .map_or(CONFIG_TIMEOUT, |ms| Duration::from_millis(u64::from(ms))),
            attempts: d
                .configure
                .as_ref()
                .and_then(|c| c.attempts)
                .unwrap_or(CONFIG_ATTEMPTS),
            configurator: None,
            host_rx: None,
            pulse_labels: Vec::new(),
        })
    }

    pub(super) fn stream_stats(&self) -> StreamStats {
        self.decoder.stats()
    }

    pub(super) fn start(&mut self, log: &mut DeviceLog<'_>) {
        if let Some(c) = self.configurator.take() {
            let (answered, keys) = c.progress();
            log.config_failed(format_args!(
                "u-blox configuration interrupted by a new connection after {answered} of {keys} keys"
            ));
        }
        let Some(rover) = &self.rover else {
            return;
        };
        let made = rover
            .items()
            .and_then(|items| Configurator::new(rover.layers, &items, self.timeout, self.attempts));
        match made {
            Ok(c) => {
                tracing::info!(device = %log.name, keys = c.progress().1, "configuring the receiver: one CFG-VALSET per key");
                self.configurator = Some(c);
            }
            Err(e) => log.config_failed(format_args!("u-blox configuration not sent: {e}")),
        }
    }

    pub(super) fn reconnect(&mut self, offset: u64, log: &mut DeviceLog<'_>) {
        self.decoder.finish();
        while let Some(out) = self.decoder.next() {
            if let twinfuse_ubx::Output::FrameError(e) = out
                && e.kind == FrameErrorKind::Truncated
            {
                log.stats.dropped_partial += 1;
            }
        }
        self.decoder = GnssDecoder::new();
        self.base_offset = offset;
    }

    pub(super) fn set_base(&mut self, offset: u64) {
        self.base_offset = offset;
    }

    pub(super) fn push(
        &mut self,
        bytes: &[u8],
        host_rx: Option<Timestamp>,
        log: &mut DeviceLog<'_>,
        accept: &mut impl FnMut(NavRecord),
    ) {
        self.host_rx = host_rx;
        self.decoder.push(bytes);
        self.drain(log, accept);
        self.check_config(log);
    }

    fn drain(&mut self, log: &mut DeviceLog<'_>, accept: &mut impl FnMut(NavRecord)) {
        let base = self.base_offset;
        while let Some(out) = self.decoder.next() {
            match out {
                twinfuse_ubx::Output::Ubx(m) => {
                    if let Some(c) = &mut self.configurator {
                        c.handle_message(&m.message);
                    }
                    if let Message::TimTp(tp) = &m.message
                        && let Some(rx) = self.host_rx
                    {
                        match pulse_of(tp) {
                            Some(pulse) => {
                                log.stats.pulse_labels += 1;
                                self.pulse_labels.push(PulseLabel {
                                    pulse,
                                    label_rx: rx,
                                });
                            }
                            None => log.stats.pulse_labels_unusable += 1,
                        }
                    }
                    self.nav.message(&m.message, m.epoch, accept);
                }
                twinfuse_ubx::Output::Nmea(_) | twinfuse_ubx::Output::Rtcm3(_) => {}
                twinfuse_ubx::Output::FrameError(e) => {
                    log.stats.framing_errors += 1;
                    log.error(base + e.offset, e);
                }
                twinfuse_ubx::Output::DecodeError(e) => {
                    log.stats.data_errors += 1;
                    let (DecodeError::PayloadLength { offset, .. }
                    | DecodeError::Field { offset, .. }) = e;
                    log.error(base + offset, e);
                }
            }
        }
    }

    pub(super) fn take_pulse_labels(&mut self) -> Vec<PulseLabel> {
        std::mem::take(&mut self.pulse_labels)
    }

    pub(super) fn finish(&mut self, log: &mut DeviceLog<'_>, accept: &mut impl FnMut(NavRecord)) {
        self.decoder.finish();
        self.drain(log, accept);
        self.nav.flush(accept);
    }

    pub(super) fn poll_transmit(&mut self, now: Duration) -> Option<Vec<u8>> {
        self.configurator
            .as_mut()
            .and_then(|c| c.poll_transmit(now))
            .map(<[u8]>::to_vec)
    }

    pub(super) fn poll_timeout(&self) -> Option<Duration> {
        self.configurator
            .as_ref()
            .and_then(Configurator::poll_timeout)
    }

    pub(super) fn handle_timeout(&mut self, now: Duration, log: &mut DeviceLog<'_>) {
        if let Some(c) = &mut self.configurator {
            c.handle_timeout(now);
        }
        self.check_config(log);
    }

    fn check_config(&mut self, log: &mut DeviceLog<'_>) {
        let Some(c) = &self.configurator else {
            return;
        };
        match c.outcome() {
            Outcome::InProgress => return,
            Outcome::Done { rejected: [] } => {
                log.stats.configured_ok += 1;
                tracing::info!(device = %log.name, keys = c.progress().1, "receiver configured");
            }
            // The receiver runs, but not as asked: a failure, with every refused key named.
            Outcome::Done { rejected } => {
                log.stats.config_rejected_keys += rejected.len() as u64;
                let keys: Vec<String> = rejected.iter().map(key_name).collect();
                log.config_failed(format_args!(
                    "u-blox CFG-VALSET refused (ACK-NAK) for {} of {} keys: {}",
                    rejected.len(),
                    c.progress().1,
                    keys.join(", ")
                ));
            }
            Outcome::Aborted { at, rejected } => {
                log.stats.config_rejected_keys += rejected.len() as u64;
                let why = match at.reason {
                    FailReason::NoReply { attempts } => {
                        format!("no ACK-ACK/ACK-NAK after {attempts} attempts")
                    }
                    FailReason::Nak => "ACK-NAK".to_owned(),
                };
                log.config_failed(format_args!(
                    "u-blox CFG-VALSET key {} of {}, {}: {why}; later keys not sent",
                    c.progress().0 + 1,
                    c.progress().1,
                    key_name(&at)
                ));
            }
        }
        self.configurator = None;
    }
}
