//! Scratch buffers kept between calls of [`crate::repair`]: at 1 MP the synthesis needs ≈ 50 MB
//! of per-pixel buffers, and on the machines measured a page fault on fresh memory costs
//! several µs (≈ 12,000 faults, 60–70 ms of system time per call). A returned buffer is reused
//! by the next call, refilled before use, so results do not depend on what it held. At most
//! [`KEPT`] buffers of each type are kept, none above [`MAX_LEN`] elements, and at most
//! [`MAX_BYTES`] per type in all, so a long-running program (the studio) that once repaired a
//! huge window does not keep gigabytes.

use std::sync::Mutex;

/// Buffers kept per element type.
const KEPT: usize = 12;
/// Longest buffer kept (elements): a 16-megapixel window's.
const MAX_LEN: usize = 1 << 24;
/// Most bytes kept per element type (a 1 MP window's buffers fit with room to spare).
const MAX_BYTES: usize = 128 << 20;

/// A pool of `Vec<T>`.
pub(crate) struct Pool<T>(Mutex<Vec<Vec<T>>>);

impl<T: Copy> Pool<T> {
    pub(crate) const fn new() -> Self {
        Pool(Mutex::new(Vec::new()))
    }

    /// `n` copies of `fill`, in the smallest kept buffer that holds them (a fresh one if none).
    pub(crate) fn take(&self, n: usize, fill: T) -> Vec<T> {
        let reused = self.0.lock().ok().and_then(|mut kept| {
            let best = (0..kept.len())
                .filter(|&j| kept[j].capacity() >= n)
                .min_by_key(|&j| kept[j].capacity())?;
            Some(kept.swap_remove(best))
        });
        match reused {
            Some(mut b) => {
                b.clear();
                b.resize(n, fill);
                b
            }
            None => vec![fill; n],
        }
    }

    /// Hands a buffer back for a later [`Pool::take`].
    pub(crate) fn give(&self, b: Vec<T>) {
        if b.capacity() == 0 || b.capacity() > MAX_LEN {
            return;
        }
        let bytes = |v: &Vec<T>| v.capacity() * std::mem::size_of::<T>();
        if bytes(&b) > MAX_BYTES {
            return;
        }
        if let Ok(mut kept) = self.0.lock() {
            // Make room by dropping the smallest kept buffers until `b` fits the byte budget.
            let mut total: usize = kept.iter().map(bytes).sum();
            while total + bytes(&b) > MAX_BYTES {
                let Some(j) = (0..kept.len()).min_by_key(|&j| kept[j].capacity()) else {
                    break;
                };
                total -= bytes(&kept[j]);
                kept.swap_remove(j);
            }
            if kept.len() < KEPT {
                kept.push(b);
            } else if let Some(j) = (0..kept.len()).min_by_key(|&j| kept[j].capacity()) {
                // Keep the larger ones: they are the ones that cost faults.
                if kept[j].capacity() < b.capacity() {
                    kept[j] = b;
                }
            }
        }
    }
}

pub(crate) static F4: Pool<[f32; 4]> = Pool::new();
pub(crate) static F3: Pool<[f32; 3]> = Pool::new();
pub(crate) static GUIDE: Pool<[[f32; 4]; 2]> = Pool::new();
pub(crate) static U32: Pool<u32> = Pool::new();
pub(crate) static BOOL: Pool<bool> = Pool::new();

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reused_buffer_is_refilled() {
        let pool: Pool<u32> = Pool::new();
        let mut a = pool.take(10, 7);
        a[3] = 99;
        let cap = a.capacity();
        pool.give(a);
        let b = pool.take(8, 0);
        assert_eq!(b, vec![0; 8]);
        assert_eq!(b.capacity(), cap, "the kept buffer is reused");
        let c = pool.take(20, 1);
        assert_eq!(c, vec![1; 20]);
    }

    #[test]
    fn the_pool_keeps_at_most_its_byte_budget() {
        let kept_bytes = |p: &Pool<[f32; 4]>| -> usize {
            p.0.lock().unwrap().iter().map(|v| v.capacity() * 16).sum()
        };
        let pool: Pool<[f32; 4]> = Pool::new();
        let each = MAX_BYTES / 16 / 3; // three of these fit, a fourth does not
        for _ in 0..4 {
            pool.give(vec![[0.0; 4]; each]);
        }
        let kept = kept_bytes(&pool);
        assert!(kept <= MAX_BYTES, "{kept} bytes kept");
        assert!(
            kept >= 2 * each * 16,
            "the budget is used: {kept} bytes kept"
        );
        pool.give(vec![[0.0; 4]; MAX_BYTES / 16 + 1]);
        assert!(
            kept_bytes(&pool) <= MAX_BYTES,
            "a buffer above the budget is not kept"
        );
    }
}
