//! Per-thread reuse of the large short-lived buffers of the rig re-render (z-buffers, projected
//! vertices, point buffers: about 40 MB a target camera at the working resolution). Allocated
//! fresh each time, glibc maps them anew and every first touch of a page faults and zeroes it:
//! a fifth of a re-render's time (docs/speed.md). A buffer handed back ([`give`]) serves the next
//! request of its type on the same thread ([`take`]); each thread keeps at most [`KEEP`] of a
//! type, so what stays mapped is bounded (a few tens of MB a thread).

use std::cell::RefCell;

/// Buffers of one type a thread keeps for reuse.
const KEEP: usize = 3;

/// An element type with a per-thread pool of buffers.
pub(crate) trait Pooled: Copy + 'static {
    /// Run `f` on this thread's pool of this type.
    fn with_pool<R>(f: impl FnOnce(&RefCell<Vec<Vec<Self>>>) -> R) -> R;
}

/// Give each listed type its per-thread pool (`pooled!(Type => STATIC_NAME, ...)`); a module's
/// own element types are listed where they are defined.
macro_rules! pooled {
    ($($t:ty => $name:ident),* $(,)?) => {
        $(
            thread_local!(static $name: std::cell::RefCell<Vec<Vec<$t>>> =
                const { std::cell::RefCell::new(Vec::new()) });
            impl $crate::scratch::Pooled for $t {
                fn with_pool<R>(f: impl FnOnce(&std::cell::RefCell<Vec<Vec<Self>>>) -> R) -> R {
                    $name.with(f)
                }
            }
        )*
    };
}
pub(crate) use pooled;

pooled!(
    f32 => F32S,
    (u32, [f32; 2]) => WINNERS,
    (f32, u32) => POINTS,
    [i32; 2] => FIXED,
    u8 => BYTES,
);

/// An empty buffer of `T` from this thread's pool (or a new one) with room for `n`.
pub(crate) fn take_empty<T: Pooled>(n: usize) -> Vec<T> {
    let mut v = T::with_pool(|p| p.borrow_mut().pop()).unwrap_or_default();
    v.clear();
    v.reserve(n);
    v
}

/// `n` copies of `fill` in a buffer from this thread's pool (or a new one).
pub(crate) fn take<T: Pooled>(n: usize, fill: T) -> Vec<T> {
    let mut v = take_empty(n);
    v.resize(n, fill);
    v
}

/// Hand `v` back to this thread's pool (dropped if the pool is full).
pub(crate) fn give<T: Pooled>(v: Vec<T>) {
    if v.capacity() == 0 {
        return;
    }
    T::with_pool(|p| {
        let mut p = p.borrow_mut();
        if p.len() < KEEP {
            p.push(v);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_buffer_handed_back_is_reused_cleared_and_the_pool_is_bounded() {
        let mut a = take(1000, 1.5f32);
        a[3] = 7.0;
        let ptr = a.as_ptr();
        give(a);
        let b = take(500, 0.0f32);
        assert_eq!(b.as_ptr(), ptr, "the buffer is reused");
        assert!(b.iter().all(|v| *v == 0.0) && b.len() == 500);
        give(b);
        for _ in 0..10 {
            give(vec![0.0f32; 10]);
        }
        assert!(f32::with_pool(|p| p.borrow().len()) <= KEEP);
    }
}
