//! The process's allocator: the system's, with transparent huge pages asked for on large buffers.
//!
//! No equation of the paper; speed only (issue 14, "page faults of fresh buffers"). A 12-megapixel
//! photo's linear RGB planes are 150 MB each, and the ratio image, its bounds, the matte and the
//! head's geometry each write fresh buffers of that order: with 4 KiB pages the kernel took one
//! fault per 4 KiB on first touch, about a third of a `relight rotate`'s time. Linux's default
//! (`transparent_hugepage=madvise`) gives 2 MiB pages only to memory that asks for them, so every
//! allocation of at least [`LARGE`] bytes asks (`madvise(MADV_HUGEPAGE)`), before it is first
//! touched. The advice changes nothing of what is computed; where the kernel has no huge pages
//! (or the call fails) the memory is the same plain memory as before.

use std::alloc::{GlobalAlloc, Layout, System};

/// Allocations at least this large ask for huge pages (four 2 MiB pages: a smaller buffer gains
/// little, and the system allocator serves it from its heap rather than its own mapping).
const LARGE: usize = 8 << 20;

/// The system allocator, advising the kernel to back large allocations with huge pages.
pub struct HugePages;

// SAFETY: every call is forwarded to `System` with the same arguments; `advise` only gives the
// kernel advice about pages inside the block `System` returned, and never reads or writes them.
unsafe impl GlobalAlloc for HugePages {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's contract for `alloc` is passed on unchanged.
        let p = unsafe { System.alloc(layout) };
        advise(p, layout.size());
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as for `alloc`.
        let p = unsafe { System.alloc_zeroed(layout) };
        advise(p, layout.size());
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as for `alloc`.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as for `alloc`.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        advise(p, new_size);
        p
    }
}

/// Asks for huge pages over the whole pages inside `[p, p + len)`, when `len` is large.
#[cfg(target_os = "linux")]
fn advise(p: *mut u8, len: usize) {
    const PAGE: usize = 4096;
    if p.is_null() || len < LARGE {
        return;
    }
    let start = (p as usize).div_ceil(PAGE) * PAGE;
    let end = (p as usize + len) / PAGE * PAGE;
    if end > start {
        // SAFETY: `[start, end)` lies inside a block the allocator has just handed out; the
        // advice does not move, free or change the contents of memory. Its result is ignored:
        // without huge pages the memory works as before.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise(_p: *mut u8, _len: usize) {}
