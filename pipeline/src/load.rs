//! Reading image files, bounded before any pixel is decoded.
//!
//! A compressed file can declare far more pixels than it holds (a 389 KB
//! PNG may declare 20000 × 20000): the declared size is read from the
//! header first and checked — against the rig's `[image]` size in
//! [`load_image_for`], against the absolute limits [`MAX_IMAGE_SIDE_PX`]
//! and [`MAX_IMAGE_PIXELS`] in [`load_image`] — and the decoder then runs
//! with a memory limit sized from that declared size
//! ([`decode_limit_bytes`]), so no file makes the loader allocate more
//! than its pixels need.
//!
//! Formats: 8- or 16-bit grey PNG or TIFF (digital numbers kept), colour
//! (converted to luma), 32-bit float RGB(A) TIFF (luma, values kept) and
//! 32-bit float grey TIFF, which the `image` crate refuses and which is
//! decoded here with the `tiff` crate (values kept).

use std::fs::File;
use std::io::{BufRead, BufReader, Seek, SeekFrom};
use std::path::Path;

use image::{ImageFormat, ImageReader, Limits};

use crate::error::Error;
use crate::gray::GrayImage;

/// Widest and tallest image a file may declare, pixels (the rig's own
/// bound on `[image]`).
pub const MAX_IMAGE_SIDE_PX: u32 = model::limits::IMAGE_SIDE_PX.hi as u32;

/// Most pixels an image may have, declared by a file or measured: 2^24
/// (16.8 Mpx, e.g. 4096 × 4096; `model::limits::IMAGE_PIXELS`). The
/// measurement holds up to about 80 bytes per
/// pixel (the image in `f32`, the filter's responses, the line images), so
/// this keeps it within about 1.3 GB.
pub const MAX_IMAGE_PIXELS: u64 = model::limits::IMAGE_PIXELS;

/// The decoder's own buffers beyond the decoded pixels (PNG rows and
/// inflate window, TIFF strips, metadata chunks), bytes.
const DECODE_MARGIN_BYTES: u64 = 16 << 20;

/// The decoder's memory limit for a declared `width × height` image: 16
/// bytes a pixel (RGBA 32-bit float, the widest layout decoded) plus a
/// margin for the decoder's own buffers; at most 528 MiB within
/// [`MAX_IMAGE_PIXELS`].
pub fn decode_limit_bytes(width: u32, height: u32) -> u64 {
    16 * width as u64 * height as u64 + DECODE_MARGIN_BYTES
}

/// Reads an image file with no rig to check it against: the declared size
/// must lie within [`MAX_IMAGE_SIDE_PX`] and [`MAX_IMAGE_PIXELS`].
pub fn load_image(path: &Path) -> Result<GrayImage, Error> {
    load_contained(path, None)
}

/// Reads an image file that must be `width_px × height_px` (the rig's
/// `[image]`): a file declaring another size is refused from its header,
/// before decoding.
pub fn load_image_for(path: &Path, width_px: u32, height_px: u32) -> Result<GrayImage, Error> {
    load_contained(path, Some((width_px, height_px)))
}

/// [`load`], with a panic inside the decoders turned into a decode error:
/// a corrupt file must never abort the program, and the decoders are
/// third-party code (the fuzzer found a TIFF whose empty `SampleFormat`
/// made `tiff` 0.10 index an empty list).
fn load_contained(path: &Path, want: Option<(u32, u32)>) -> Result<GrayImage, Error> {
    std::panic::catch_unwind(|| load(path, want)).unwrap_or_else(|panic| {
        let why = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown".into());
        Err(Error::ImageDecode {
            path: path.display().to_string(),
            message: format!("the decoder failed on this file ({why})"),
        })
    })
}

/// What the header says: the declared size and whether the pixels are one
/// 32-bit sample (a grey float TIFF, decoded with the `tiff` crate).
struct Header {
    width: u32,
    height: u32,
    gray32: bool,
}

fn load(path: &Path, want: Option<(u32, u32)>) -> Result<GrayImage, Error> {
    let name = path.display().to_string();
    let decode_err = |message: String| Error::ImageDecode {
        path: name.clone(),
        message,
    };
    let file = File::open(path).map_err(|e| Error::Io {
        path: name.clone(),
        message: e.to_string(),
    })?;
    let mut input = BufReader::new(file);
    let format = ImageReader::new(&mut input)
        .with_guessed_format()
        .map_err(|e| decode_err(e.to_string()))?
        .format();
    let header = read_header(&mut input, format).map_err(decode_err)?;
    check_declared(&name, &header, want)?;
    input
        .seek(SeekFrom::Start(0))
        .map_err(|e| decode_err(e.to_string()))?;
    let max_alloc = decode_limit_bytes(header.width, header.height);
    let img = if header.gray32 {
        let data = decode_gray32_tiff(input, &header, max_alloc).map_err(decode_err)?;
        GrayImage {
            width: header.width,
            height: header.height,
            data,
        }
    } else {
        let mut reader = ImageReader::new(input);
        if let Some(f) = format {
            reader.set_format(f);
        }
        let mut limits = Limits::default();
        limits.max_image_width = Some(header.width);
        limits.max_image_height = Some(header.height);
        limits.max_alloc = Some(max_alloc);
        reader.limits(limits);
        let dynamic = reader.decode().map_err(|e| decode_err(e.to_string()))?;
        GrayImage::from_dynamic(&dynamic).map_err(|e| match e {
            Error::ImageDecode { message, .. } => decode_err(message),
            other => other,
        })?
    };
    if (img.width, img.height) != (header.width, header.height) {
        return Err(decode_err(format!(
            "decoded {} × {} px but the header declares {} × {} px",
            img.width, img.height, header.width, header.height
        )));
    }
    Ok(img)
}

/// The declared size and layout, from the header alone. TIFF headers are
/// read with the `tiff` crate (the `image` crate refuses grey float files
/// before it reports their size); the others with the `image` crate's
/// decoder, which reads no pixel data when it is made.
fn read_header<R: BufRead + Seek>(
    input: &mut R,
    format: Option<ImageFormat>,
) -> Result<Header, String> {
    if format == Some(ImageFormat::Tiff) {
        let mut dec = tiff::decoder::Decoder::new(&mut *input).map_err(|e| e.to_string())?;
        let (width, height) = dec.dimensions().map_err(|e| e.to_string())?;
        let gray32 = dec.colortype().map_err(|e| e.to_string())? == tiff::ColorType::Gray(32);
        return Ok(Header {
            width,
            height,
            gray32,
        });
    }
    let mut reader = ImageReader::new(&mut *input);
    if let Some(f) = format {
        reader.set_format(f);
    }
    // Metadata only: the margin bounds what the header's chunks may take.
    let mut limits = Limits::default();
    limits.max_alloc = Some(DECODE_MARGIN_BYTES);
    reader.limits(limits);
    let (width, height) = reader.into_dimensions().map_err(|e| e.to_string())?;
    Ok(Header {
        width,
        height,
        gray32: false,
    })
}

/// The declared size against the rig's, or against the absolute limits.
fn check_declared(name: &str, h: &Header, want: Option<(u32, u32)>) -> Result<(), Error> {
    let (w, ht) = (h.width, h.height);
    if let Some((want_w, want_h)) = want
        && (w, ht) != (want_w, want_h)
    {
        return Err(Error::DeclaredSize {
            path: name.into(),
            width: w,
            height: ht,
            allowed: format!("the rig's [image] size, {want_w} × {want_h} px"),
        });
    }
    let pixels = w as u64 * ht as u64;
    if w == 0 || ht == 0 || w > MAX_IMAGE_SIDE_PX || ht > MAX_IMAGE_SIDE_PX {
        return Err(Error::DeclaredSize {
            path: name.into(),
            width: w,
            height: ht,
            allowed: format!("1 to {MAX_IMAGE_SIDE_PX} px a side"),
        });
    }
    if pixels > MAX_IMAGE_PIXELS {
        return Err(Error::DeclaredSize {
            path: name.into(),
            width: w,
            height: ht,
            allowed: format!("at most {MAX_IMAGE_PIXELS} pixels ({pixels} declared)"),
        });
    }
    Ok(())
}

/// A grey TIFF of one 32-bit sample a pixel, decoded with the `tiff`
/// crate within `max_alloc` bytes; float samples keep their values.
fn decode_gray32_tiff<R: BufRead + Seek>(
    input: R,
    h: &Header,
    max_alloc: u64,
) -> Result<Vec<f32>, String> {
    let mut limits = tiff::decoder::Limits::default();
    let bytes = usize::try_from(max_alloc).unwrap_or(usize::MAX);
    limits.decoding_buffer_size = bytes;
    limits.intermediate_buffer_size = DECODE_MARGIN_BYTES as usize;
    limits.ifd_value_size = DECODE_MARGIN_BYTES as usize;
    let mut dec = tiff::decoder::Decoder::new(input)
        .map_err(|e| e.to_string())?
        .with_limits(limits);
    let data = match dec.read_image().map_err(|e| e.to_string())? {
        tiff::decoder::DecodingResult::F32(v) => v,
        _ => {
            return Err("a 32-bit grey TIFF of integer samples is not supported \
                        (8- or 16-bit integer or 32-bit float grey are)"
                .into());
        }
    };
    let n = h.width as usize * h.height as usize;
    if data.len() != n {
        return Err(format!(
            "decoded {} values for the declared {} × {} px",
            data.len(),
            h.width,
            h.height
        ));
    }
    Ok(data)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh directory for one test's files.
    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("pipeline-load-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// CRC-32 (IEEE, reflected, polynomial 0xEDB88320), bit by bit: the
    /// plain reference every PNG chunk's checksum follows.
    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in bytes {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    (c >> 1) ^ 0xEDB8_8320
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    /// A valid 16 × 16 8-bit grey PNG whose IHDR then declares
    /// `width × height` (its checksum recomputed, so only the size is
    /// wrong): the shape of a decompression bomb.
    fn png_declaring(width: u32, height: u32) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        image::DynamicImage::ImageLuma8(image::GrayImage::from_pixel(16, 16, image::Luma([9])))
            .write_to(&mut out, ImageFormat::Png)
            .unwrap();
        let mut png = out.into_inner();
        // Signature (8), IHDR length (4) and type (4), then width, height.
        assert_eq!(&png[12..16], b"IHDR");
        png[16..20].copy_from_slice(&width.to_be_bytes());
        png[20..24].copy_from_slice(&height.to_be_bytes());
        let crc = crc32(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        png
    }

    #[test]
    fn crc32_known_answer() {
        // The checksum every PNG ends with: IEND's type, no data.
        assert_eq!(crc32(b"IEND"), 0xAE42_6082);
    }

    #[test]
    fn decompression_bomb_is_refused_from_its_header() {
        let d = dir("bomb");
        let p = d.join("bomb.png");
        std::fs::write(&p, png_declaring(20_000, 20_000)).unwrap();
        // Checked against the rig's size…
        let e = load_image_for(&p, 1008, 1018).unwrap_err();
        let text = e.to_string();
        assert!(
            matches!(
                e,
                Error::DeclaredSize {
                    width: 20_000,
                    height: 20_000,
                    ..
                }
            ),
            "{text}"
        );
        for part in [
            "bomb.png",
            "declares 20000 × 20000",
            "1008 × 1018",
            "before decoding",
        ] {
            assert!(text.contains(part), "{part:?} missing from {text:?}");
        }
        // …and, with no rig, against the absolute pixel limit.
        let e = load_image(&p).unwrap_err();
        assert!(
            matches!(e, Error::DeclaredSize { width: 20_000, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("16777216 pixels"), "{e}");
    }

    #[test]
    fn declared_size_within_the_limits_still_needs_its_data() {
        // 16 × 16 pixels of data declared as 17 × 16: the size passes, the
        // decoder then finds the data short.
        let d = dir("short");
        let p = d.join("short.png");
        std::fs::write(&p, png_declaring(17, 16)).unwrap();
        assert!(matches!(
            load_image(&p).unwrap_err(),
            Error::ImageDecode { .. }
        ));
        let e = load_image_for(&p, 16, 16).unwrap_err();
        assert!(matches!(e, Error::DeclaredSize { width: 17, .. }), "{e}");
    }

    #[test]
    fn sixteen_bit_png_of_the_rig_size_loads() {
        let d = dir("png16");
        let p = d.join("ok.png");
        let buf = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(7, 5, |x, y| {
            image::Luma([(9000 * x + 11 * y) as u16])
        });
        image::DynamicImage::ImageLuma16(buf).save(&p).unwrap();
        let g = load_image_for(&p, 7, 5).unwrap();
        assert_eq!((g.width, g.height), (7, 5));
        assert_eq!(g.get(6, 4), 54044.0);
        assert_eq!(load_image(&p).unwrap(), g);
        let e = load_image_for(&p, 5, 7).unwrap_err();
        assert!(e.to_string().contains("declares 7 × 5 px"), "{e}");
    }

    #[test]
    fn float_gray_tiff_keeps_its_values() {
        use tiff::encoder::{TiffEncoder, colortype::Gray32Float};
        let (w, h) = (5u32, 3u32);
        let values: Vec<f32> = vec![
            0.0, 0.125, -3.5, 1e-7, 65535.5, //
            0.1, 0.2, 0.3, 7.25e5, -0.0, //
            1.0, 2.0, 4.0, 8.0, 16.0,
        ];
        let d = dir("f32");
        let p = d.join("gray32f.tif");
        {
            let file = std::fs::File::create(&p).unwrap();
            let mut enc = TiffEncoder::new(std::io::BufWriter::new(file)).unwrap();
            enc.write_image::<Gray32Float>(w, h, &values).unwrap();
        }
        for g in [load_image(&p).unwrap(), load_image_for(&p, w, h).unwrap()] {
            assert_eq!((g.width, g.height), (w, h));
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&g.data), bits(&values));
        }
        let e = load_image_for(&p, 3, 5).unwrap_err();
        assert!(e.to_string().contains("declares 5 × 3 px"), "{e}");
    }

    #[test]
    fn corrupt_or_missing_file_is_an_error() {
        let d = dir("bad");
        let p = d.join("bad.png");
        std::fs::write(&p, b"\x89PNG\r\n\x1a\nnot really a png").unwrap();
        let err = load_image(&p).unwrap_err();
        assert!(matches!(err, Error::ImageDecode { .. }), "{err}");
        let err = load_image(&d.join("missing.png")).unwrap_err();
        assert!(matches!(err, Error::Io { .. }), "{err}");
    }

    #[test]
    fn decode_limit_is_sized_from_the_declared_pixels() {
        // 16 bytes a pixel plus the 16 MiB margin; the largest allowed
        // image stays within 528 MiB.
        assert_eq!(
            decode_limit_bytes(1008, 1018),
            16 * 1008 * 1018 + (16 << 20)
        );
        assert_eq!(
            decode_limit_bytes(1 << 13, 1 << 12),
            (512 << 20) + (16 << 20)
        );
    }

    /// A corrupt TIFF (found by the fuzzer) on which the `tiff` crate
    /// panics: an error naming the file, not an abort.
    #[test]
    fn a_decoder_panic_is_a_decode_error() {
        const BYTES: &[u8] = &[
            0x49, 0x49, 0x2a, 0x00, 0x58, 0x01, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x00,
            0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x27, 0xca, 0x04, 0xf1,
            0xf8, 0x17, 0x59, 0x31, 0x6b, 0xa0, 0xe5, 0xc8, 0x65, 0x5d, 0xcd, 0x93, 0xe2, 0xa2,
            0xee, 0xb4, 0x6d, 0x8a, 0x6f, 0xfa, 0x6c, 0x8c, 0x37, 0x83, 0x55, 0xb9, 0xae, 0x85,
            0xbd, 0x1f, 0xed, 0x20, 0xae, 0xf0, 0xb0, 0x2f, 0x94, 0x01, 0xaa, 0x5c, 0xe6, 0x0b,
            0x37, 0xde, 0x87, 0x1a, 0x55, 0x6a, 0xf3, 0xb2, 0x6d, 0xde, 0xf3, 0xca, 0x3e, 0xaf,
            0x3d, 0xaf, 0xfd, 0xaa, 0x61, 0xdc, 0x90, 0x55, 0xd0, 0x49, 0xf6, 0x16, 0xfd, 0xf3,
            0x5d, 0x0e, 0xdb, 0x0f, 0x26, 0xbe, 0xe4, 0x63, 0x22, 0x1d, 0x78, 0x53, 0x4e, 0xb1,
            0xaf, 0x83, 0x63, 0x92, 0x0d, 0x85, 0xc5, 0xbb, 0xf9, 0x7c, 0xfc, 0x57, 0xf2, 0x1e,
            0x4d, 0x75, 0xf9, 0x3a, 0x8d, 0xe9, 0x4e, 0x58, 0x5f, 0x26, 0x6c, 0xe9, 0x5b, 0x4d,
            0xaf, 0xb0, 0xdf, 0xcf, 0xc7, 0xaf, 0xfa, 0xf9, 0xf9, 0x34, 0xa9, 0x3c, 0xa7, 0x29,
            0x6b, 0x6d, 0xe0, 0x1e, 0x3c, 0x14, 0xc6, 0xaf, 0x70, 0xbf, 0x25, 0x80, 0x04, 0x5a,
            0xf1, 0xe0, 0xe6, 0xb1, 0x81, 0x07, 0x2b, 0x49, 0xb5, 0x8e, 0x50, 0x08, 0x30, 0x49,
            0x68, 0x9d, 0xb2, 0xa5, 0x09, 0xeb, 0x1c, 0x68, 0x80, 0x44, 0x98, 0xf9, 0xe1, 0x02,
            0xf9, 0x93, 0x99, 0x98, 0xcc, 0x52, 0x13, 0x7f, 0xb7, 0x25, 0x39, 0xc7, 0xae, 0x2f,
            0x88, 0xa6, 0xe1, 0xbc, 0xe8, 0x8e, 0xc1, 0xc5, 0xe9, 0x5c, 0x6a, 0x8b, 0xa1, 0x85,
            0xee, 0x4d, 0x36, 0xc3, 0x9a, 0x58, 0xa9, 0x70, 0xd1, 0x50, 0xea, 0xaa, 0xdb, 0x63,
            0x63, 0x50, 0x08, 0x41, 0x70, 0x93, 0xf0, 0xa8, 0x75, 0x2a, 0xa9, 0x02, 0x96, 0x38,
            0x52, 0xcb, 0xb4, 0xa3, 0x21, 0x71, 0xbe, 0x1c, 0x67, 0x90, 0xe2, 0x1c, 0xbc, 0x4d,
            0xfc, 0x55, 0x2f, 0x98, 0x33, 0xe7, 0x80, 0x40, 0x32, 0x66, 0x51, 0x7e, 0x9c, 0x9f,
            0x26, 0x57, 0xef, 0xa8, 0x13, 0xf2, 0x9e, 0xcb, 0xee, 0xdd, 0x20, 0x2d, 0xd6, 0x7d,
            0x1f, 0x62, 0xfe, 0xf7, 0xfd, 0xca, 0xef, 0x1b, 0x6e, 0x32, 0xdb, 0xcd, 0x2b, 0x49,
            0xb1, 0x90, 0xbc, 0x7f, 0x51, 0x36, 0xc6, 0x22, 0xec, 0x81, 0xb9, 0x75, 0xeb, 0x62,
            0x05, 0xa8, 0xa1, 0xf7, 0xa6, 0xbd, 0xad, 0x71, 0x3e, 0xd3, 0x89, 0xa4, 0x9e, 0xef,
            0xc7, 0x39, 0x2f, 0x5d, 0xc6, 0x13, 0xf4, 0x42, 0x0e, 0x00, 0x00, 0x01, 0x04, 0x00,
            0x01, 0x00, 0x00, 0x00, 0x10, 0x00, 0x00, 0x00, 0x01, 0x01, 0x04, 0x00, 0x01, 0x00,
            0x00, 0x00, 0x14, 0x00, 0x00, 0x00, 0x02, 0x01, 0x03, 0x00, 0x01, 0x00, 0x00, 0x00,
            0x08, 0x00, 0x00, 0x00, 0x03, 0x01, 0x03, 0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x00,
            0x00, 0x00, 0x06, 0x01, 0x03, 0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00,
            0x11, 0x01, 0x04, 0x00, 0x01, 0x00, 0x00, 0x00, 0x18, 0x00, 0x00, 0x00, 0x15, 0x01,
            0x03, 0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x16, 0x01, 0x04, 0x00,
            0x01, 0x00, 0x00, 0x00, 0x24, 0xf4, 0x00, 0x00, 0x17, 0x01, 0x04, 0x00, 0x01, 0x00,
            0x00, 0x00, 0x40, 0x01, 0x00, 0x00, 0x1a, 0x01, 0x05, 0x00, 0x01, 0x00, 0x00, 0x00,
            0x08, 0x00, 0x00, 0x00, 0x1b, 0x01, 0x05, 0x00, 0x01, 0x00, 0x00, 0x00, 0x10, 0x00,
            0x00, 0x00, 0x28, 0x01, 0x03, 0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00,
            0x3d, 0x01, 0x03, 0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x53, 0x01,
            0x03, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
        ];
        let dir = std::env::temp_dir().join(format!("pipeline-panic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("corrupt.tif");
        std::fs::write(&p, BYTES).unwrap();
        for e in [
            load_image(&p).unwrap_err(),
            load_image_for(&p, 1, 1).unwrap_err(),
        ] {
            assert!(matches!(e, Error::ImageDecode { .. }), "{e}");
            assert!(e.to_string().contains("corrupt.tif"), "{e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
