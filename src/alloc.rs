//! The daemon's global allocator: the system allocator, with every block of 4 KiB or more
//! starting on a cache line. glibc starts a large block 16 bytes into a line, so each
//! 64-byte vector load or store of a frame channel touched two lines (benches/fusion.rs:
//! the merge went from ~200 to ~165 us when aligned). The binary and the benchmarks use it.
//!
//! Written here because the crates that force an alignment wrap the unstable `Allocator`
//! trait (nightly only); this is the stable `GlobalAlloc` over `std::alloc::System`.

use std::alloc::{GlobalAlloc, Layout, System};

/// Blocks at least this large are line-aligned; smaller ones keep their own alignment (a
/// line for every small block would waste memory for no access that spans lines).
const LARGE: usize = 4096;
const LINE: usize = 64;

/// `#[global_allocator] static A: LineAligned = LineAligned;`
pub struct LineAligned;

/// The layout actually asked of the system allocator for `layout`: a function of size and
/// alignment alone, so `dealloc` and `realloc` recompute what `alloc` used.
fn adjusted(layout: Layout) -> Layout {
    if layout.size() >= LARGE && layout.align() < LINE {
        // A power of two no smaller than the old alignment, and size < isize::MAX - 63
        // for any block the system could give anyway.
        Layout::from_size_align(layout.size(), LINE).unwrap_or(layout)
    } else {
        layout
    }
}

// SAFETY: every call forwards to `System` with the layout `adjusted` derives from the
// caller's, the same one for a block's allocation and its release; a block whose adjusted
// alignment would change on `realloc` is moved to a new block of the new layout.
unsafe impl GlobalAlloc for LineAligned {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        unsafe { System.alloc(adjusted(layout)) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        unsafe { System.alloc_zeroed(adjusted(layout)) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, adjusted(layout)) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let old = adjusted(layout);
        let Ok(new) = Layout::from_size_align(new_size, layout.align()).map(adjusted) else {
            return std::ptr::null_mut();
        };
        if old.align() == new.align() {
            return unsafe { System.realloc(ptr, old, new_size) };
        }
        let moved = unsafe { System.alloc(new) };
        if !moved.is_null() {
            unsafe {
                std::ptr::copy_nonoverlapping(ptr, moved, layout.size().min(new_size));
                System.dealloc(ptr, old);
            }
        }
        moved
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_blocks_start_on_a_line_and_keep_their_bytes_through_realloc() {
        let a = LineAligned;
        unsafe {
            let small = Layout::from_size_align(100, 4).unwrap();
            let large = Layout::from_size_align(1 << 18, 4).unwrap();
            let p = a.alloc(large);
            assert!(!p.is_null() && (p as usize).is_multiple_of(LINE));
            for i in 0..64 {
                *p.add(i) = i as u8;
            }
            // Shrinking below the threshold moves the block to the small layout...
            let q = a.realloc(p, large, 100);
            assert!(!q.is_null());
            assert!((0..64).all(|i| *q.add(i) == i as u8));
            // ... and growing it back moves it to a line again.
            let r = a.realloc(q, small, 1 << 20);
            assert!(!r.is_null() && (r as usize).is_multiple_of(LINE));
            assert!((0..64).all(|i| *r.add(i) == i as u8));
            a.dealloc(r, Layout::from_size_align(1 << 20, 4).unwrap());
            let z = a.alloc_zeroed(large);
            assert!((z as usize).is_multiple_of(LINE) && *z.add(1000) == 0);
            a.dealloc(z, large);
        }
    }
}
