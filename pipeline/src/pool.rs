//! A pool of large buffers reused from one measurement to the next.
//!
//! A measurement builds several image-sized arrays and lists of tens of
//! thousands of line pixels. Freshly allocated, each page of them faults on
//! its first touch, which on one core costs as much as a stage of the
//! pipeline; taken from here ([`take_buffer`], [`take_buffer_dirty`],
//! [`take_empty`]) and given back when done ([`recycle_buffer`]), they are
//! warm. A taken buffer is zeroed or emptied first, or, from
//! [`take_buffer_dirty`], goes to a caller that overwrites every value: no
//! result ever depends on what a buffer held before.

/// Most large buffers kept for reuse (see [`take_buffer`]).
const POOL_CAP: usize = 32;

/// Large buffers returned by finished measurements. Fresh allocations of
/// image-sized buffers are costly: each page of a new mapping faults on its
/// first touch, which on one core took as long as the whole filter.
static POOL: std::sync::Mutex<Vec<Box<dyn std::any::Any + Send>>> =
    std::sync::Mutex::new(Vec::new());

/// A pooled buffer of type `T` with capacity for `len` values, if any.
fn from_pool<T: Send + 'static>(len: usize) -> Option<Vec<T>> {
    let mut pool = POOL.lock().unwrap_or_else(|e| e.into_inner());
    let k = pool.iter().position(|b| {
        b.downcast_ref::<Vec<T>>()
            .is_some_and(|v| v.capacity() >= len)
    })?;
    pool.swap_remove(k).downcast::<Vec<T>>().ok().map(|b| *b)
}

/// A zeroed buffer of `len` values, from the pool when one of that type
/// and at least that capacity is there, otherwise freshly allocated.
pub fn take_buffer<T: Copy + Default + Send + 'static>(len: usize) -> Vec<T> {
    match from_pool::<T>(len) {
        Some(mut v) => {
            v.clear();
            v.resize(len, T::default());
            v
        }
        None => vec![T::default(); len],
    }
}

/// A buffer of `len` values for a caller that overwrites every one of
/// them: from the pool its old contents are left in place (no zeroing
/// pass), fresh it is zeroed.
pub fn take_buffer_dirty<T: Copy + Default + Send + 'static>(len: usize) -> Vec<T> {
    match from_pool::<T>(len) {
        Some(mut v) => {
            v.truncate(len);
            v.resize(len, T::default());
            v
        }
        None => vec![T::default(); len],
    }
}

/// An empty vector with room for at least `cap` values, from the pool when
/// one of that type and capacity is there: for the large lists a
/// measurement builds by pushing.
pub fn take_empty<T: Copy + Send + 'static>(cap: usize) -> Vec<T> {
    match from_pool::<T>(cap) {
        Some(mut v) => {
            v.clear();
            v
        }
        None => Vec::with_capacity(cap),
    }
}

/// Returns a buffer to the pool for [`take_buffer`] (small buffers are
/// simply dropped; past `POOL_CAP` buffers the oldest is dropped).
pub fn recycle_buffer<T: Copy + Send + 'static>(v: Vec<T>) {
    if v.capacity() * std::mem::size_of::<T>() < 1 << 16 {
        return;
    }
    let mut pool = POOL.lock().unwrap_or_else(|e| e.into_inner());
    pool.push(Box::new(v));
    if pool.len() > POOL_CAP {
        pool.swap_remove(0);
    }
}
