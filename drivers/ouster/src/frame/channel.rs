//! `ChannelBuf`: the storage of one pixel channel of a `LidarFrame`, a fixed-length, zeroed
//! slice whose start is cache-line aligned. A `Vec` from the global allocator starts 16 bytes
//! into a line (glibc), so every 64-byte run the decoder writes straddled two lines.
//! Derefs to a slice, so readers use it as `&[T]`.

use std::alloc::{Layout, alloc_zeroed, dealloc, handle_alloc_error};
use std::fmt;
use std::ops::{Deref, DerefMut};
use std::ptr::NonNull;

/// Alignment of every non-empty channel: one cache line.
pub const CHANNEL_ALIGN: usize = 64;

mod sealed {
    pub trait Sealed {}
    impl Sealed for u16 {}
    impl Sealed for u32 {}
}

/// Element types of a channel: plain integers, for which all-zero bytes are the value 0.
pub trait ChannelValue: sealed::Sealed + Copy + Default + Send + Sync + 'static {}
impl ChannelValue for u16 {}
impl ChannelValue for u32 {}

/// One channel of a frame (see the module docs). Its length is fixed at creation.
pub struct ChannelBuf<T: ChannelValue> {
    ptr: NonNull<T>,
    len: usize,
}

// SAFETY: a `ChannelBuf` owns its elements exclusively, as a `Vec<T>` does, and `T` is a
// plain integer, so moving or sharing it across threads is as safe as for `Vec<T>`.
unsafe impl<T: ChannelValue> Send for ChannelBuf<T> {}
// SAFETY: as above; `&ChannelBuf` only gives out `&[T]`.
unsafe impl<T: ChannelValue> Sync for ChannelBuf<T> {}

impl<T: ChannelValue> ChannelBuf<T> {
    /// `len` zeroes. Panics only where `Vec` would: the size overflows `isize`.
    pub fn zeroed(len: usize) -> ChannelBuf<T> {
        if len == 0 {
            return ChannelBuf::default();
        }
        let layout = Self::layout(len);
        // SAFETY: `layout` has a non-zero size (len > 0 and T is not zero-sized).
        let raw = unsafe { alloc_zeroed(layout) };
        let Some(ptr) = NonNull::new(raw.cast::<T>()) else {
            handle_alloc_error(layout)
        };
        ChannelBuf { ptr, len }
    }

    fn layout(len: usize) -> Layout {
        len.checked_mul(size_of::<T>())
            .and_then(|size| Layout::from_size_align(size, CHANNEL_ALIGN).ok())
            .unwrap_or_else(|| panic!("channel of {len} values does not fit the address space"))
    }
}

impl<T: ChannelValue> Default for ChannelBuf<T> {
    /// An empty channel (a profile without this field).
    fn default() -> ChannelBuf<T> {
        ChannelBuf {
            ptr: NonNull::dangling(),
            len: 0,
        }
    }
}

impl<T: ChannelValue> Drop for ChannelBuf<T> {
    fn drop(&mut self) {
        if self.len != 0 {
            // SAFETY: a non-empty buffer was allocated by `zeroed` with exactly this layout.
            unsafe { dealloc(self.ptr.as_ptr().cast(), Self::layout(self.len)) };
        }
    }
}

impl<T: ChannelValue> Deref for ChannelBuf<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        // SAFETY: `ptr` is aligned for T and either dangling with len 0 or the start of an
        // allocation of `len` initialised (zeroed, then only written as T) values owned by
        // `self`, which outlives the borrow.
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl<T: ChannelValue> DerefMut for ChannelBuf<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        // SAFETY: as in `deref`; `&mut self` makes the borrow exclusive.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }
}

impl<T: ChannelValue> Clone for ChannelBuf<T> {
    fn clone(&self) -> ChannelBuf<T> {
        let mut c = ChannelBuf::zeroed(self.len);
        c.copy_from_slice(self);
        c
    }
}

impl<T: ChannelValue + fmt::Debug> fmt::Debug for ChannelBuf<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(&**self, f)
    }
}

impl<T: ChannelValue + PartialEq> PartialEq for ChannelBuf<T> {
    fn eq(&self, other: &ChannelBuf<T>) -> bool {
        **self == **other
    }
}

impl<T: ChannelValue + Eq> Eq for ChannelBuf<T> {}

impl<T: ChannelValue + PartialEq> PartialEq<[T]> for ChannelBuf<T> {
    fn eq(&self, other: &[T]) -> bool {
        **self == *other
    }
}

impl<T: ChannelValue + PartialEq> PartialEq<Vec<T>> for ChannelBuf<T> {
    fn eq(&self, other: &Vec<T>) -> bool {
        **self == **other
    }
}

impl<'a, T: ChannelValue> IntoIterator for &'a ChannelBuf<T> {
    type Item = &'a T;
    type IntoIter = std::slice::Iter<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl<'a, T: ChannelValue> IntoIterator for &'a mut ChannelBuf<T> {
    type Item = &'a mut T;
    type IntoIter = std::slice::IterMut<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter_mut()
    }
}

impl<T: ChannelValue> From<&[T]> for ChannelBuf<T> {
    fn from(values: &[T]) -> ChannelBuf<T> {
        let mut c = ChannelBuf::zeroed(values.len());
        c.copy_from_slice(values);
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zeroed_aligned_writable_and_cloned() {
        for len in [1, 15, 16, 17, 4096, 131_072] {
            let mut a = ChannelBuf::<u32>::zeroed(len);
            let mut b = ChannelBuf::<u16>::zeroed(len);
            assert_eq!((a.len(), b.len()), (len, len));
            assert_eq!(a.as_ptr() as usize % CHANNEL_ALIGN, 0);
            assert_eq!(b.as_ptr() as usize % CHANNEL_ALIGN, 0);
            assert!((&a).into_iter().all(|&v| v == 0) && b.iter().all(|&v| v == 0));
            for (i, (x, y)) in (&mut a).into_iter().zip(&mut b).enumerate() {
                *x = i as u32 * 3;
                *y = i as u16;
            }
            let c = a.clone();
            assert_eq!(c, a);
            assert_eq!(c.as_ptr() as usize % CHANNEL_ALIGN, 0);
            assert_ne!(c.as_ptr(), a.as_ptr());
            let v: Vec<u16> = b.to_vec();
            assert_eq!(b, v);
            assert_eq!(ChannelBuf::from(&v[..]), b);
            // Moved to another thread and dropped there.
            std::thread::spawn(move || drop((a, b))).join().unwrap();
        }
    }

    #[test]
    fn empty_channel() {
        let e = ChannelBuf::<u16>::zeroed(0);
        assert!(e.is_empty());
        assert_eq!(e, ChannelBuf::default());
        assert_eq!(e.clone(), e);
        assert_eq!(format!("{e:?}"), "[]");
    }
}
