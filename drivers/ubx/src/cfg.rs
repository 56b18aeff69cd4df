//! CFG-VALSET for a ZED-F9P rover: measurement rate, which messages on which port, and the
//! port's input/output protocols, as `ublox` crate key/value items and as frame bytes.
//! Nothing is sent here; ingest writes the bytes and [`crate::Configurator`] checks ACKs.

use ublox::cfg_rate::AlignmentToReferenceTime;
use ublox::cfg_val::CfgVal;
use ublox::packets::cfg_val::{CfgLayerSet, CfgValSetBuilder};

use crate::error::ConfigError;

/// The receiver port the daemon is connected to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Port {
    Uart1,
    Uart2,
    Usb,
}

/// The periodic UBX messages the daemon uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputMessage {
    NavPvt,
    NavHpPosLlh,
    NavTimeUtc,
    NavTimeLs,
    NavCov,
    NavRelPosNed,
    NavEoe,
    TimTp,
}

/// Protocols enabled on the port, each direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PortProtocols {
    pub ubx: bool,
    pub nmea: bool,
    pub rtcm3: bool,
}

/// Configuration layers a CFG-VALSET writes (RAM takes effect now; BBR and flash survive
/// a reset).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layers {
    pub ram: bool,
    pub bbr: bool,
    pub flash: bool,
}

impl Layers {
    pub const RAM: Layers = Layers {
        ram: true,
        bbr: false,
        flash: false,
    };
    pub fn bits(self) -> u8 {
        u8::from(self.ram) | (u8::from(self.bbr) << 1) | (u8::from(self.flash) << 2)
    }
    fn to_ublox(self) -> CfgLayerSet {
        CfgLayerSet::from_bits_truncate(self.bits())
    }
}

/// What the daemon asks of a ZED-F9P rover at start.
#[derive(Clone, Debug, PartialEq)]
pub struct RoverConfig {
    pub port: Port,
    /// Measurement period in ms (100 = 10 Hz).
    pub meas_period_ms: u16,
    /// Measurements per navigation solution.
    pub nav_rate: u16,
    /// Align epochs to GPS time, not UTC: GPS time has no leap seconds.
    pub time_ref_gps: bool,
    /// (message, output every N epochs; 0 = off).
    pub messages: Vec<(OutputMessage, u8)>,
    pub input: PortProtocols,
    pub output: PortProtocols,
    /// RAM only by default: a power cycle restores the receiver's saved configuration.
    pub layers: Layers,
}

impl RoverConfig {
    /// 10 Hz, GPS-aligned epochs, every message this crate types on each epoch (TIM-TP is
    /// once per pulse), UBX only out, UBX + RTCM3 corrections in.
    pub fn zed_f9p_rover(port: Port) -> Self {
        use OutputMessage::*;
        RoverConfig {
            port,
            meas_period_ms: 100,
            nav_rate: 1,
            time_ref_gps: true,
            messages: vec![
                (NavPvt, 1),
                (NavHpPosLlh, 1),
                (NavCov, 1),
                (NavRelPosNed, 1),
                (NavTimeUtc, 1),
                (NavTimeLs, 10),
                (TimTp, 1),
                (NavEoe, 1),
            ],
            input: PortProtocols {
                ubx: true,
                nmea: false,
                rtcm3: true,
            },
            output: PortProtocols {
                ubx: true,
                nmea: false,
                rtcm3: false,
            },
            layers: Layers::RAM,
        }
    }

    /// The key/value items, in the order they are sent: output protocols first, so the
    /// port goes quiet of NMEA before anything else, then rate, then messages.
    pub fn items(&self) -> Result<Vec<CfgVal>, ConfigError> {
        if self.meas_period_ms < 25 {
            return Err(ConfigError::MeasPeriod(u32::from(self.meas_period_ms)));
        }
        let mut items = protocol_items(self.port, self.output, self.input);
        items.push(CfgVal::RateMeas(self.meas_period_ms));
        items.push(CfgVal::RateNav(self.nav_rate));
        items.push(CfgVal::RateTimeref(if self.time_ref_gps {
            AlignmentToReferenceTime::Gps
        } else {
            AlignmentToReferenceTime::Utc
        }));
        items.extend(self.messages.iter().map(|&(m, r)| msg_out(m, self.port, r)));
        Ok(items)
    }
}

/// One complete CFG-VALSET frame (sync to checksum) setting `items` in `layers`.
pub fn valset_frame(layers: Layers, items: &[CfgVal]) -> Result<Vec<u8>, ConfigError> {
    if items.len() > 64 {
        return Err(ConfigError::TooManyItems(items.len()));
    }
    let mut out = Vec::with_capacity(8 + 4 + items.iter().map(CfgVal::len).sum::<usize>());
    CfgValSetBuilder {
        version: 0,
        layers: layers.to_ublox(),
        reserved1: 0,
        cfg_data: items,
    }
    .extend_to(&mut out);
    Ok(out)
}

/// Numeric key id of an item (what u-blox documents and a NAK report names).
pub fn key_id(item: &CfgVal) -> u32 {
    item.key() as u32
}

fn protocol_items(port: Port, out: PortProtocols, inp: PortProtocols) -> Vec<CfgVal> {
    use CfgVal::*;
    match port {
        Port::Uart1 => vec![
            Uart1OutProtUbx(out.ubx),
            Uart1OutProtNmea(out.nmea),
            Uart1OutProtRtcm3x(out.rtcm3),
            Uart1InProtUbx(inp.ubx),
            Uart1InProtNmea(inp.nmea),
            Uart1InProtRtcm3x(inp.rtcm3),
        ],
        Port::Uart2 => vec![
            Uart2OutProtUbx(out.ubx),
            Uart2OutProtNmea(out.nmea),
            Uart2OutProtRtcm3x(out.rtcm3),
            Uart2InProtUbx(inp.ubx),
            Uart2InProtNmea(inp.nmea),
            Uart2InProtRtcm3x(inp.rtcm3),
        ],
        Port::Usb => vec![
            UsbOutProtUbx(out.ubx),
            UsbOutProtNmea(out.nmea),
            UsbOutProtRtcm3x(out.rtcm3),
            UsbInProtUbx(inp.ubx),
            UsbInProtNmea(inp.nmea),
            UsbInProtRtcm3x(inp.rtcm3),
        ],
    }
}

fn msg_out(m: OutputMessage, port: Port, rate: u8) -> CfgVal {
    use CfgVal::*;
    use OutputMessage as M;
    use Port as P;
    match (m, port) {
        (M::NavPvt, P::Uart1) => MsgOutUbxNavPvtUart1(rate),
        (M::NavPvt, P::Uart2) => MsgOutUbxNavPvtUart2(rate),
        (M::NavPvt, P::Usb) => MsgOutUbxNavPvtUsb(rate),
        (M::NavHpPosLlh, P::Uart1) => MsgOutUbxNavHpPosLlhUart1(rate),
        (M::NavHpPosLlh, P::Uart2) => MsgOutUbxNavHpPosLlhUart2(rate),
        (M::NavHpPosLlh, P::Usb) => MsgOutUbxNavHpPosLlhUsb(rate),
        (M::NavTimeUtc, P::Uart1) => MsgOutUbxNavTimeUtcUart1(rate),
        (M::NavTimeUtc, P::Uart2) => MsgOutUbxNavTimeUtcUart2(rate),
        (M::NavTimeUtc, P::Usb) => MsgOutUbxNavTimeUtcUsb(rate),
        (M::NavTimeLs, P::Uart1) => MsgOutUbxNavTimeLsUart1(rate),
        (M::NavTimeLs, P::Uart2) => MsgOutUbxNavTimeLsUart2(rate),
        (M::NavTimeLs, P::Usb) => MsgOutUbxNavTimeLsUsb(rate),
        (M::NavCov, P::Uart1) => MsgOutUbxNavCovUart1(rate),
        (M::NavCov, P::Uart2) => MsgOutUbxNavCovUart2(rate),
        (M::NavCov, P::Usb) => MsgOutUbxNavCovUsb(rate),
        (M::NavRelPosNed, P::Uart1) => MsgOutUbxNavRelposNedUart1(rate),
        (M::NavRelPosNed, P::Uart2) => MsgOutUbxNavRelposNedUart2(rate),
        (M::NavRelPosNed, P::Usb) => MsgOutUbxNavRelposNedUsb(rate),
        (M::NavEoe, P::Uart1) => MsgOutUbxNavEoeUart1(rate),
        (M::NavEoe, P::Uart2) => MsgOutUbxNavEoeUart2(rate),
        (M::NavEoe, P::Usb) => MsgOutUbxNavEoeUsb(rate),
        (M::TimTp, P::Uart1) => MsgOutUbxTimTpUart1(rate),
        (M::TimTp, P::Uart2) => MsgOutUbxTimTpUart2(rate),
        (M::TimTp, P::Usb) => MsgOutUbxTimTpUsb(rate),
    }
}
