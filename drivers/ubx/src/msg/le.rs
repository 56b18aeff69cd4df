//! Little-endian field access for the few bytes the `ublox` crate reads wrongly or not at
//! all, and the writer behind the `emit` side of each typed message.

/// `N` bytes at `off`, zeros if the payload is shorter (callers have checked the length).
pub(crate) fn bytes_at<const N: usize>(b: &[u8], off: usize) -> [u8; N] {
    let mut out = [0u8; N];
    if let Some(src) = b.get(off..off + N) {
        out.copy_from_slice(src);
    }
    out
}

pub(crate) fn u16_at(b: &[u8], off: usize) -> u16 {
    u16::from_le_bytes(bytes_at(b, off))
}

/// Builds a fixed-size payload field by field.
pub(crate) struct Writer<const N: usize>(pub [u8; N]);

impl<const N: usize> Writer<N> {
    pub fn new() -> Self {
        Writer([0; N])
    }
    pub fn put(&mut self, off: usize, bytes: &[u8]) -> &mut Self {
        if let Some(dst) = self.0.get_mut(off..off + bytes.len()) {
            dst.copy_from_slice(bytes);
        }
        self
    }
}
