//! Images as the pipeline sees them: [`GrayImage`], a single-channel `f32`
//! image in row-major order (any scale: 0..1, raw 8- or 16-bit DN), and
//! [`BinaryImage`], the one-pixel-wide line image the line filter produces.
//!
//! Files are read by [`crate::load_image`] and [`crate::load_image_for`]
//! (`load.rs`), which hand the decoded image to
//! [`GrayImage::from_dynamic`]. Decoding failures are reported as
//! [`Error::ImageDecode`], never as panics.

use image::DynamicImage;

use crate::error::Error;

/// A single-channel image, row-major, pixel `(u, v)` at `data[v * width + u]`.
#[derive(Debug, Clone, PartialEq)]
pub struct GrayImage {
    pub width: u32,
    pub height: u32,
    pub data: Vec<f32>,
}

impl GrayImage {
    /// An image of `width × height` pixels, all `value`.
    pub fn filled(width: u32, height: u32, value: f32) -> Self {
        GrayImage {
            width,
            height,
            data: vec![value; width as usize * height as usize],
        }
    }

    /// Converts a decoded image: gray images keep their digital numbers
    /// (8-bit 0..255, 16-bit 0..65535), colour images are converted to luma
    /// at 16 bits, floating-point images keep their values.
    pub fn from_dynamic(img: &DynamicImage) -> Result<Self, Error> {
        let (width, height) = (img.width(), img.height());
        if width == 0 || height == 0 {
            return Err(Error::ImageDecode {
                path: "<memory>".into(),
                message: "the image is empty (0 pixels)".into(),
            });
        }
        let data: Vec<f32> = match img {
            DynamicImage::ImageLuma8(b) => b.as_raw().iter().map(|&p| p as f32).collect(),
            DynamicImage::ImageLuma16(b) => b.as_raw().iter().map(|&p| p as f32).collect(),
            DynamicImage::ImageLumaA8(b) => b.pixels().map(|p| p.0[0] as f32).collect(),
            DynamicImage::ImageLumaA16(b) => b.pixels().map(|p| p.0[0] as f32).collect(),
            DynamicImage::ImageRgb32F(_) | DynamicImage::ImageRgba32F(_) => {
                img.to_luma32f().as_raw().clone()
            }
            _ => img.to_luma16().as_raw().iter().map(|&p| p as f32).collect(),
        };
        Ok(GrayImage {
            width,
            height,
            data,
        })
    }

    /// The value at `(u, v)`; the caller keeps the indices in range.
    pub fn get(&self, u: usize, v: usize) -> f32 {
        self.data[v * self.width as usize + u]
    }
}

/// Encodes an image as a 16-bit grayscale PNG, values rounded and clamped
/// to 0..65535 (a `GrayImage` in digital numbers round-trips exactly).
pub fn encode_png16(img: &GrayImage) -> Result<Vec<u8>, Error> {
    use image::ImageEncoder;
    let mut bytes = Vec::with_capacity(img.data.len() * 2);
    for v in &img.data {
        bytes.extend_from_slice(&(v.round().clamp(0.0, 65535.0) as u16).to_ne_bytes());
    }
    let mut buf = Vec::new();
    image::codecs::png::PngEncoder::new(std::io::Cursor::new(&mut buf))
        .write_image(&bytes, img.width, img.height, image::ExtendedColorType::L16)
        .map_err(|e| Error::Io {
            path: "<png>".into(),
            message: e.to_string(),
        })?;
    Ok(buf)
}

/// A binary image (0 or 255 per pixel), row-major like [`GrayImage`].
#[derive(Debug, Clone, PartialEq)]
pub struct BinaryImage {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

impl BinaryImage {
    /// An all-zero image.
    pub fn new(width: u32, height: u32) -> Self {
        BinaryImage {
            width,
            height,
            data: vec![0; width as usize * height as usize],
        }
    }

    /// True when the pixel `(u, v)` is set.
    pub fn is_set(&self, u: usize, v: usize) -> bool {
        self.data[v * self.width as usize + u] != 0
    }

    /// Number of set pixels.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&p| p != 0).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sixteen_bit_gray_keeps_its_numbers() {
        let buf = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(3, 2, |x, y| {
            image::Luma([(1000 * x + 7 * y) as u16])
        });
        let g = GrayImage::from_dynamic(&DynamicImage::ImageLuma16(buf)).unwrap();
        assert_eq!((g.width, g.height), (3, 2));
        assert_eq!(g.get(2, 1), 2007.0);
    }

    #[test]
    fn png16_round_trips() {
        let mut g = GrayImage::filled(5, 4, 0.0);
        for (k, v) in g.data.iter_mut().enumerate() {
            *v = (k * 3001) as f32;
        }
        let back =
            GrayImage::from_dynamic(&image::load_from_memory(&encode_png16(&g).unwrap()).unwrap())
                .unwrap();
        assert_eq!(back, g);
    }
}
