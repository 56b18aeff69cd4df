//! Writing lidar packets from `HeaderRepr` / `ColumnRepr` / `PixelRepr`, the inverse of the
//! `LidarPacket` accessors, through the same `PacketFormat` table. The simulator uses it to
//! produce packets that real decoders (ours and ouster-sdk) accept.

use crate::error::EmitError;
use crate::format::{ENCODER_TICKS_PER_REV, FOOTER_FILLER, Footer, PacketFormat};
use crate::packet::{CRC64, ColumnRepr, HeaderRepr, PACKET_TYPE_LIDAR, PixelRepr};

impl PacketFormat {
    /// Writes one lidar packet into `out` (all bytes are written; reserved bytes become 0).
    ///
    /// * `columns.len()` == columns_per_packet, `pixels[col * H + row]`,
    ///   `out.len()` == `lidar_packet_size()`.
    /// * Values are quantised to the field's unit and clamped to its width (RNG15 range in
    ///   8 mm units, NIR in 16-count units, RNG19 range to 19 bits, ...).
    /// * LEGACY: each column gets the header's frame_id, encoder = measurement_id * 90112 / W,
    ///   status 0xFFFFFFFF (valid) or 0. Profiles: status 1 or 0.
    /// * Footer: written as the firmware in the metadata would (`PacketFormat::footer`):
    ///   CRC-64/XZ for FW >= 2.5 STANDARD or an unreadable version, the 0xdeadbeef0000c0de
    ///   filler for FW 2.3/2.4, zeros for FW 2.2 and FUSA headers.
    pub fn emit_lidar(
        &self,
        header: &HeaderRepr,
        columns: &[ColumnRepr],
        pixels: &[PixelRepr],
        out: &mut [u8],
    ) -> Result<(), EmitError> {
        let h = self.pixels_per_column;
        if out.len() != self.packet_size {
            return Err(EmitError::BufferSize {
                expected: self.packet_size,
                actual: out.len(),
            });
        }
        if columns.len() != self.columns_per_packet {
            return Err(EmitError::ColumnCount {
                expected: self.columns_per_packet,
                actual: columns.len(),
            });
        }
        if pixels.len() != self.columns_per_packet * h {
            return Err(EmitError::PixelCount {
                expected: self.columns_per_packet * h,
                actual: pixels.len(),
            });
        }
        let w = self.columns_per_frame as u32;
        if let Some((i, c)) = columns
            .iter()
            .enumerate()
            .find(|(_, c)| u32::from(c.measurement_id) >= w)
        {
            return Err(EmitError::MeasurementId {
                column: i,
                measurement_id: c.measurement_id,
                columns: w,
            });
        }

        out.fill(0);
        if let Some(hl) = &self.header {
            hl.packet_type.write(out, 0, u64::from(PACKET_TYPE_LIDAR));
            hl.frame_id.write(out, 0, u64::from(header.frame_id));
            hl.init_id.write(out, 0, u64::from(header.init_id));
            hl.prod_sn.write(out, 0, header.prod_sn);
            hl.alert_flags.write(out, 0, u64::from(header.alert_flags));
            hl.countdown_thermal_shutdown.write(
                out,
                0,
                u64::from(header.countdown_thermal_shutdown),
            );
            hl.countdown_shot_limiting
                .write(out, 0, u64::from(header.countdown_shot_limiting));
            hl.thermal_shutdown
                .write(out, 0, u64::from(header.thermal_shutdown));
            hl.shot_limiting
                .write(out, 0, u64::from(header.shot_limiting));
        }

        let cl = &self.column;
        let pl = &self.pixel;
        for (i, (col, px)) in columns.iter().zip(pixels.chunks_exact(h)).enumerate() {
            let base = self.column_offset(i);
            cl.timestamp.write(out, base, col.timestamp_ns);
            cl.measurement_id
                .write(out, base, u64::from(col.measurement_id));
            let status = match (col.valid, self.header.is_some()) {
                (false, _) => 0,
                (true, true) => 1,
                (true, false) => 0xFFFF_FFFF,
            };
            cl.status.write(out, base, status);
            if let Some(f) = cl.frame_id {
                f.write(out, base, u64::from(header.frame_id));
            }
            if let Some(f) = cl.encoder {
                let ticks =
                    u64::from(col.measurement_id) * u64::from(ENCODER_TICKS_PER_REV) / u64::from(w);
                f.write(out, base, ticks);
            }
            for (row, p) in px.iter().enumerate() {
                let pb = base + self.col_header_size + row * self.pixel_size;
                pl.range.write(out, pb, u64::from(p.range_mm));
                pl.reflectivity.write(out, pb, u64::from(p.reflectivity));
                pl.near_ir.write(out, pb, u64::from(p.near_ir));
                let opt = |f: Option<crate::format::Field>, out: &mut [u8], v: u64| {
                    if let Some(f) = f {
                        f.write(out, pb, v);
                    }
                };
                opt(pl.signal, out, u64::from(p.signal));
                opt(pl.range2, out, u64::from(p.range2_mm));
                opt(pl.reflectivity2, out, u64::from(p.reflectivity2));
                opt(pl.signal2, out, u64::from(p.signal2));
            }
        }

        let n = out.len();
        match self.footer {
            Footer::None | Footer::Zero => {}
            Footer::Filler => out[n - 8..].copy_from_slice(&FOOTER_FILLER.to_le_bytes()),
            Footer::Crc64 => {
                let crc = CRC64.checksum(&out[..n - 8]);
                out[n - 8..].copy_from_slice(&crc.to_le_bytes());
            }
        }
        Ok(())
    }
}
