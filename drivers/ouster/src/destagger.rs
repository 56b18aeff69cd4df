//! Destagger and stagger (ouster.md section 6.2): per-row circular column shift between the
//! staggered image (column = measurement_id, what packets and `XyzLut` use) and the
//! destaggered one (columns aligned in azimuth, what people look at and merge).

/// Row shift as a left offset in 0..width: `(width + shift % width) % width`, as the SDK.
fn row_offset(shift: i32, width: usize) -> usize {
    let w = i64::try_from(width).unwrap_or(i64::MAX);
    (i64::from(shift).rem_euclid(w)) as usize
}

/// Number of whole rows described by all inputs.
fn rows(shifts: &[i32], width: usize, src: usize, dst: usize) -> usize {
    if width == 0 {
        return 0;
    }
    shifts.len().min(src / width).min(dst / width)
}

/// `dst[u][(v + shift[u]) mod W] = src[u][v]` for row-major images of `width` columns.
/// Only whole rows present in `shifts`, `src` and `dst` are written.
pub fn destagger<T: Copy>(shifts: &[i32], width: usize, src: &[T], dst: &mut [T]) {
    for u in 0..rows(shifts, width, src.len(), dst.len()) {
        let off = row_offset(shifts[u], width);
        let s = &src[u * width..(u + 1) * width];
        let d = &mut dst[u * width..(u + 1) * width];
        d[off..].copy_from_slice(&s[..width - off]);
        d[..off].copy_from_slice(&s[width - off..]);
    }
}

/// The inverse of `destagger`: `dst[u][v] = src[u][(v + shift[u]) mod W]`.
pub fn stagger<T: Copy>(shifts: &[i32], width: usize, src: &[T], dst: &mut [T]) {
    for u in 0..rows(shifts, width, src.len(), dst.len()) {
        let off = row_offset(shifts[u], width);
        let s = &src[u * width..(u + 1) * width];
        let d = &mut dst[u * width..(u + 1) * width];
        d[..width - off].copy_from_slice(&s[off..]);
        d[width - off..].copy_from_slice(&s[..off]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn destagger_moves_columns_right_by_shift() {
        let src: Vec<u32> = (0..8).collect(); // 2 rows x 4 cols
        let mut dst = vec![0; 8];
        destagger(&[1, -1], 4, &src, &mut dst);
        assert_eq!(dst, [3, 0, 1, 2, 5, 6, 7, 4]);
        let mut back = vec![0; 8];
        stagger(&[1, -1], 4, &dst, &mut back);
        assert_eq!(back, src);
    }

    #[test]
    fn large_and_negative_shifts_wrap() {
        let src: Vec<u8> = (0..5).collect();
        let mut a = vec![0; 5];
        let mut b = vec![0; 5];
        destagger(&[12], 5, &src, &mut a);
        destagger(&[2], 5, &src, &mut b);
        assert_eq!(a, b);
        destagger(&[-3], 5, &src, &mut a);
        assert_eq!(a, b);
    }

    #[test]
    fn short_inputs_write_only_whole_rows() {
        let src = [1u8, 2, 3, 4, 5];
        let mut dst = [0u8; 3];
        destagger(&[1, 1], 2, &src, &mut dst);
        assert_eq!(dst, [2, 1, 0]);
        destagger(&[1], 0, &src, &mut dst);
    }
}
