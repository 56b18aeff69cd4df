//! Stream selection: which configured stream a datagram belongs to, by destination port and
//! (optionally) source address. Several sensors on one port are told apart here by source,
//! and by serial later in the driver; datagrams of no stream are dropped and counted.

use std::fmt;
use std::net::IpAddr;

use super::Datagram;
use super::sink::DatagramSink;

/// What one stream receives: a destination port, from one source or from any.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct StreamMatch {
    pub dst_port: u16,
    pub src_ip: Option<IpAddr>,
}

/// Why a datagram went to no stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unselected {
    /// No stream listens on its destination port.
    UnknownPort,
    /// Streams listen on the port, but each for another source.
    UnknownSource,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SelectStats {
    pub selected: u64,
    pub unknown_port: u64,
    pub unknown_source: u64,
}

#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SelectorError {
    #[error("streams {first} and {second} both take port {dst_port} from {}", Source(*src_ip))]
    Ambiguous {
        first: usize,
        second: usize,
        dst_port: u16,
        src_ip: Option<IpAddr>,
    },
    #[error("{matches} streams but {sinks} sinks")]
    SinkCount { matches: usize, sinks: usize },
}

struct Source(Option<IpAddr>);

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(ip) => write!(f, "{ip}"),
            None => f.write_str("any source"),
        }
    }
}

/// Maps datagrams to stream indices (positions in the list it was built from). A stream
/// with a source address wins over a stream on the same port that takes any source.
#[derive(Clone, Debug)]
pub struct StreamSelector {
    matches: Vec<StreamMatch>,
    stats: SelectStats,
}

impl StreamSelector {
    pub fn new(matches: Vec<StreamMatch>) -> Result<Self, SelectorError> {
        // IPv4-mapped IPv6 sources (from a dual-stack socket) compare as IPv4.
        let matches: Vec<StreamMatch> = matches
            .into_iter()
            .map(|m| StreamMatch {
                src_ip: m.src_ip.map(|ip| ip.to_canonical()),
                ..m
            })
            .collect();
        for (second, m) in matches.iter().enumerate() {
            if let Some(first) = matches[..second].iter().position(|o| o == m) {
                return Err(SelectorError::Ambiguous {
                    first,
                    second,
                    dst_port: m.dst_port,
                    src_ip: m.src_ip,
                });
            }
        }
        Ok(Self {
            matches,
            stats: SelectStats::default(),
        })
    }

    pub fn streams(&self) -> &[StreamMatch] {
        &self.matches
    }

    pub fn stats(&self) -> SelectStats {
        self.stats
    }

    /// The stream of a datagram sent to `dst_port` from `src_ip`, without counting.
    pub fn classify(&self, dst_port: u16, src_ip: IpAddr) -> Result<usize, Unselected> {
        let src_ip = src_ip.to_canonical();
        let mut port_known = false;
        let mut any_source = None;
        for (i, m) in self.matches.iter().enumerate() {
            if m.dst_port != dst_port {
                continue;
            }
            port_known = true;
            match m.src_ip {
                Some(ip) if ip == src_ip => return Ok(i),
                Some(_) => {}
                None => any_source = any_source.or(Some(i)),
            }
        }
        match (any_source, port_known) {
            (Some(i), _) => Ok(i),
            (None, true) => Err(Unselected::UnknownSource),
            (None, false) => Err(Unselected::UnknownPort),
        }
    }

    /// The stream of `datagram`, counting the outcome.
    pub fn select(&mut self, datagram: &Datagram) -> Option<usize> {
        match self.classify(datagram.dst.port(), datagram.src.ip()) {
            Ok(i) => {
                self.stats.selected += 1;
                Some(i)
            }
            Err(Unselected::UnknownPort) => {
                self.stats.unknown_port += 1;
                None
            }
            Err(Unselected::UnknownSource) => {
                self.stats.unknown_source += 1;
                None
            }
        }
    }
}

/// A sink that sends each datagram to its stream's sink: what a receiver that serves
/// several streams (one port, several sensors; or a whole capture) is given.
pub struct StreamRouter<S> {
    selector: StreamSelector,
    sinks: Vec<S>,
}

impl<S: DatagramSink> StreamRouter<S> {
    /// `sinks[i]` receives stream `i`.
    pub fn new(selector: StreamSelector, sinks: Vec<S>) -> Result<Self, SelectorError> {
        if sinks.len() != selector.matches.len() {
            return Err(SelectorError::SinkCount {
                matches: selector.matches.len(),
                sinks: sinks.len(),
            });
        }
        Ok(Self { selector, sinks })
    }

    pub fn stats(&self) -> SelectStats {
        self.selector.stats()
    }

    pub fn sinks(&self) -> &[S] {
        &self.sinks
    }
}

impl<S: DatagramSink> DatagramSink for StreamRouter<S> {
    fn deliver(&mut self, datagram: Datagram) {
        if let Some(sink) = self
            .selector
            .select(&datagram)
            .and_then(|i| self.sinks.get_mut(i))
        {
            sink.deliver(datagram);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::Timestamp;
    use std::net::{Ipv4Addr, Ipv6Addr, SocketAddr};

    const A: IpAddr = IpAddr::V4(Ipv4Addr::new(169, 254, 92, 158));
    const B: IpAddr = IpAddr::V4(Ipv4Addr::new(169, 254, 238, 111));

    fn from(src: IpAddr, port: u16) -> Datagram {
        Datagram {
            src: SocketAddr::new(src, 50_000),
            dst: SocketAddr::new(Ipv4Addr::new(169, 254, 100, 204).into(), port),
            host_rx: Timestamp::default(),
            payload: vec![],
        }
    }

    fn m(dst_port: u16, src_ip: Option<IpAddr>) -> StreamMatch {
        StreamMatch { dst_port, src_ip }
    }

    #[test]
    fn two_sensors_on_one_port_by_source() {
        let mut s =
            StreamSelector::new(vec![m(7502, Some(A)), m(7502, Some(B)), m(7503, None)]).unwrap();
        assert_eq!(s.select(&from(A, 7502)), Some(0));
        assert_eq!(s.select(&from(B, 7502)), Some(1));
        assert_eq!(s.select(&from(B, 7503)), Some(2));
        let other = IpAddr::V4(Ipv4Addr::new(10, 0, 0, 9));
        assert_eq!(s.select(&from(other, 7502)), None);
        assert_eq!(s.select(&from(A, 9999)), None);
        assert_eq!(s.select(&from(A, 9999)), None);
        let st = s.stats();
        assert_eq!((st.selected, st.unknown_source, st.unknown_port), (3, 1, 2));
    }

    #[test]
    fn specific_source_wins_over_any_and_mapped_v6_matches_v4() {
        let s = StreamSelector::new(vec![m(7502, None), m(7502, Some(A))]).unwrap();
        assert_eq!(s.classify(7502, A), Ok(1));
        assert_eq!(s.classify(7502, B), Ok(0));
        let IpAddr::V4(a4) = A else { unreachable!() };
        assert_eq!(s.classify(7502, IpAddr::V6(a4.to_ipv6_mapped())), Ok(1));
        assert_eq!(s.classify(7502, IpAddr::V6(Ipv6Addr::LOCALHOST)), Ok(0));
    }

    #[test]
    fn duplicate_streams_are_refused() {
        let e = StreamSelector::new(vec![m(7502, Some(A)), m(7503, None), m(7502, Some(A))]);
        assert_eq!(
            e.unwrap_err(),
            SelectorError::Ambiguous {
                first: 0,
                second: 2,
                dst_port: 7502,
                src_ip: Some(A)
            }
        );
    }

    #[test]
    fn router_delivers_to_the_stream_sink() {
        let sel = StreamSelector::new(vec![m(7502, Some(A)), m(7502, Some(B))]).unwrap();
        let mut got: [Vec<IpAddr>; 2] = [vec![], vec![]];
        {
            let [ga, gb] = &mut got;
            let sinks: Vec<Box<dyn FnMut(Datagram) + '_>> = vec![
                Box::new(|d: Datagram| ga.push(d.src.ip())),
                Box::new(|d: Datagram| gb.push(d.src.ip())),
            ];
            let mut r = StreamRouter::new(sel, sinks).unwrap();
            for d in [from(B, 7502), from(A, 7502), from(A, 1)] {
                r.deliver(d);
            }
            assert_eq!(r.stats().unknown_port, 1);
        }
        assert_eq!(got, [vec![A], vec![B]]);
        let sel = StreamSelector::new(vec![m(1, None)]).unwrap();
        let none: Vec<fn(Datagram)> = vec![];
        assert!(StreamRouter::new(sel, none).is_err());
    }
}
