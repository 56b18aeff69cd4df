//! When each message of a simulated serial log is due on the wire: the schedule a live run
//! writes the log to its pseudo-terminal by, so a log and its live stream are the same bytes.

/// Host time (TAI ns) at which the bytes of a log up to an offset have left the device.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SerialTimeline {
    /// (due TAI ns, end offset in the log), both increasing.
    due: Vec<(i64, usize)>,
}

impl SerialTimeline {
    pub(crate) fn push(&mut self, due_tai_ns: i64, end: usize) {
        self.due.push((due_tai_ns, end));
    }

    /// Messages (or epochs of messages) in the log.
    pub fn len(&self) -> usize {
        self.due.len()
    }

    pub fn is_empty(&self) -> bool {
        self.due.is_empty()
    }

    /// Each entry as (due TAI ns, byte range of the log), in order.
    pub fn chunks(&self) -> impl Iterator<Item = (i64, std::ops::Range<usize>)> + '_ {
        let starts = std::iter::once(0).chain(self.due.iter().map(|d| d.1));
        self.due
            .iter()
            .zip(starts)
            .map(|(&(t, end), start)| (t, start..end))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cover_the_log_in_order() {
        let mut t = SerialTimeline::default();
        t.push(10, 3);
        t.push(20, 3);
        t.push(30, 8);
        let c: Vec<_> = t.chunks().collect();
        assert_eq!(c, vec![(10, 0..3), (20, 3..3), (30, 3..8)]);
        assert_eq!(t.len(), 3);
    }
}
