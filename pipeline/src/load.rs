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
    load(path, None)
}

/// Reads an image file that must be `width_px × height_px` (the rig's
/// `[image]`): a file declaring another size is refused from its header,
/// before decoding.
pub fn load_image_for(path: &Path, width_px: u32, height_px: u32) -> Result<GrayImage, Error> {
    load(path, Some((width_px, height_px)))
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
}
