//! linuxptp's management client: `pmc -u -b 0 'GET TIME_STATUS_NP' 'GET PORT_DATA_SET'`.
//! Each response is a header line `<port identity> seq <n> RESPONSE MANAGEMENT <ID>` and
//! `name value` lines (linuxptp pmc.c `pmc_show`; Red Hat's "Using the PTP Management
//! Client" shows the same). We read master_offset, gmPresent, gmIdentity and portState.

/// ptp4l's port state (linuxptp util.c `ps_str`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PortState {
    Initializing,
    Faulty,
    Disabled,
    Listening,
    PreMaster,
    Master,
    Passive,
    Uncalibrated,
    Slave,
    GrandMaster,
    Unknown(String),
}

impl PortState {
    fn parse(s: &str) -> Self {
        match s {
            "INITIALIZING" => Self::Initializing,
            "FAULTY" => Self::Faulty,
            "DISABLED" => Self::Disabled,
            "LISTENING" => Self::Listening,
            "PRE_MASTER" => Self::PreMaster,
            "MASTER" => Self::Master,
            "PASSIVE" => Self::Passive,
            "UNCALIBRATED" => Self::Uncalibrated,
            "SLAVE" => Self::Slave,
            "GRAND_MASTER" => Self::GrandMaster,
            other => Self::Unknown(other.to_owned()),
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PtpStatus {
    pub master_offset_ns: Option<i64>,
    pub gm_present: Option<bool>,
    pub gm_identity: Option<String>,
    pub port_state: Option<PortState>,
}

#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PtpParseError {
    #[error("pmc output line {line}: {name} = {value:?} is not valid")]
    Value {
        line: usize,
        name: &'static str,
        value: String,
    },
    #[error("pmc output has no TIME_STATUS_NP or PORT_DATA_SET response")]
    NoResponse,
}

impl PtpStatus {
    pub fn parse(text: &str) -> Result<Self, PtpParseError> {
        let mut s = Self::default();
        let mut seen = false;
        for (i, line) in text.lines().enumerate() {
            let mut words = line.split_whitespace();
            let (Some(name), Some(value)) = (words.next(), words.next()) else {
                continue;
            };
            let bad = |name| PtpParseError::Value {
                line: i + 1,
                name,
                value: value.to_owned(),
            };
            match name {
                "master_offset" => {
                    s.master_offset_ns = Some(value.parse().map_err(|_| bad("master_offset"))?);
                    seen = true;
                }
                "gmPresent" => {
                    s.gm_present = Some(match value {
                        "true" => true,
                        "false" => false,
                        _ => return Err(bad("gmPresent")),
                    });
                }
                "gmIdentity" => s.gm_identity = Some(value.to_owned()),
                "portState" => {
                    s.port_state = Some(PortState::parse(value));
                    seen = true;
                }
                _ => {}
            }
        }
        if seen {
            Ok(s)
        } else {
            Err(PtpParseError::NoResponse)
        }
    }

    /// ptp4l follows a grandmaster: its port is SLAVE (gmPresent can stay true after the
    /// master is gone, so the port state decides when it is known).
    pub fn is_locked(&self) -> bool {
        match &self.port_state {
            Some(p) => *p == PortState::Slave,
            None => self.gm_present == Some(true),
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// Recorded in the layout pmc prints (pmc.c formats; values as in Red Hat's guide).
    pub const LOCKED: &str = "sending: GET TIME_STATUS_NP
\t90e2ba.fffe.20c7f8-0 seq 0 RESPONSE MANAGEMENT TIME_STATUS_NP
\t\tmaster_offset              310
\t\tingress_time               1361545089345029441
\t\tcumulativeScaledRateOffset   +1.000000000
\t\tscaledLastGmPhaseChange    0
\t\tgmTimeBaseIndicator        0
\t\tlastGmPhaseChange          0x0000'0000000000000000.0000
\t\tgmPresent                  true
\t\tgmIdentity                 00a069.fffe.0b552d
sending: GET PORT_DATA_SET
\t90e2ba.fffe.20c7f8-1 seq 1 RESPONSE MANAGEMENT PORT_DATA_SET
\t\tportIdentity            90e2ba.fffe.20c7f8-1
\t\tportState               SLAVE
\t\tlogMinDelayReqInterval  0
\t\tpeerMeanPathDelay       0
\t\tlogAnnounceInterval     1
\t\tannounceReceiptTimeout  3
\t\tlogSyncInterval         0
\t\tdelayMechanism          1
\t\tlogMinPdelayReqInterval 0
\t\tversionNumber           2
";

    pub const LISTENING: &str = "sending: GET TIME_STATUS_NP
\t90e2ba.fffe.20c7f8-0 seq 0 RESPONSE MANAGEMENT TIME_STATUS_NP
\t\tmaster_offset              0
\t\tingress_time               0
\t\tcumulativeScaledRateOffset   +0.000000000
\t\tscaledLastGmPhaseChange    0
\t\tgmTimeBaseIndicator        0
\t\tlastGmPhaseChange          0x0000'0000000000000000.0000
\t\tgmPresent                  true
\t\tgmIdentity                 90e2ba.fffe.20c7f8
sending: GET PORT_DATA_SET
\t90e2ba.fffe.20c7f8-1 seq 1 RESPONSE MANAGEMENT PORT_DATA_SET
\t\tportIdentity            90e2ba.fffe.20c7f8-1
\t\tportState               LISTENING
";

    #[test]
    fn locked_and_listening() {
        let p = PtpStatus::parse(LOCKED).unwrap();
        assert_eq!(p.master_offset_ns, Some(310));
        assert_eq!(p.gm_present, Some(true));
        assert_eq!(p.gm_identity.as_deref(), Some("00a069.fffe.0b552d"));
        assert_eq!(p.port_state, Some(PortState::Slave));
        assert!(p.is_locked());
        let l = PtpStatus::parse(LISTENING).unwrap();
        assert_eq!(l.port_state, Some(PortState::Listening));
        assert!(!l.is_locked());
    }

    #[test]
    fn bad_or_empty_output() {
        assert_eq!(
            PtpStatus::parse("sending: GET TIME_STATUS_NP\n"),
            Err(PtpParseError::NoResponse)
        );
        assert_eq!(
            PtpStatus::parse("\t\tmaster_offset  12x\n"),
            Err(PtpParseError::Value {
                line: 1,
                name: "master_offset",
                value: "12x".into()
            })
        );
        let odd = LOCKED.replace("SLAVE", "WEIRD");
        let p = PtpStatus::parse(&odd).unwrap();
        assert_eq!(p.port_state, Some(PortState::Unknown("WEIRD".into())));
    }
}
