//! [`Scratch`]: the large buffers of a measurement, owned by the caller.
//!
//! A measurement builds several image-sized arrays and lists of tens of
//! thousands of line pixels. Freshly allocated, each page of them faults on
//! its first touch, which on one core costs as much as a stage of the
//! pipeline. A caller measuring many images keeps one `Scratch` and passes
//! it to every [`crate::measure_with`]; [`crate::measure`] uses a fresh one.
//! Every buffer is emptied, zeroed or wholly overwritten before it is read,
//! so no result depends on what a buffer held before (a test measures one
//! image with a scratch that measured another).

use crate::stages::FramePoint;
use crate::stages::extract::ExtractScratch;
use crate::stages::filter::FilterScratch;
use crate::stages::ridges::LinePixel;

/// Reusable buffers of [`crate::measure_with`]; `Default` is empty.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    /// The filtered window, when it is not the whole image.
    pub(crate) window: Vec<f32>,
    /// The filter's row passes and responses.
    pub(crate) filter: FilterScratch<f32>,
    /// The line strength over the window.
    pub(crate) strength: Vec<f32>,
    /// The line pixels of the ridge stage.
    pub(crate) pixels: Vec<LinePixel>,
    /// Their ideal positions.
    pub(crate) exact: Vec<[f64; 2]>,
    /// The line pixels inside the ring, in the frame.
    pub(crate) points: Vec<FramePoint>,
    /// Votes, vote lists, accumulator and flags of the extraction.
    pub(crate) extract: ExtractScratch,
}

/// Makes `v` hold `len` zeros (default values). When it must grow, a new
/// allocation of zeros comes from the allocator already zeroed (fresh
/// pages, no writing pass), as a one-off measurement's buffers do; a reused
/// buffer is zeroed in place.
pub(crate) fn reset_zeroed<T: Copy + Default>(v: &mut Vec<T>, len: usize) {
    if v.capacity() < len {
        *v = vec![T::default(); len];
    } else {
        v.clear();
        v.resize(len, T::default());
    }
}

#[cfg(test)]
mod tests {
    use super::reset_zeroed;

    #[test]
    fn reset_zeroed_zeroes_old_values_and_new_ones() {
        let mut v = vec![7u32; 10];
        reset_zeroed(&mut v, 6);
        assert_eq!(v, vec![0; 6]);
        reset_zeroed(&mut v, 40);
        assert_eq!(v, vec![0; 40]);
    }
}
