//! Image-stack formats: PNG, TIFF (one page or a stack of pages, any integer or float
//! greyscale, 1-bit bilevel as bool: the stored bit, 1 = True, as tifffile reads it), and folders of numbered slices. Columns are x, rows y
//! (row 0 is y = 0), pages and slices z. ImageJ TIFFs give their voxel size.

use super::raw::Flat;
use super::{extension, IoError};
use crate::volume::{VoxelSize, Voxels};
use std::cmp::Ordering;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// One 2D page: `width × height` samples, row-major (x fastest).
pub(super) struct Page {
    pub width: usize,
    pub height: usize,
    pub samples: Flat,
}

/// A stack of equal pages as voxels (3D when there are several, else 2D).
fn stack(path: &Path, pages: Vec<Page>, name: &str) -> Result<(Voxels, usize), IoError> {
    let mut iter = pages.into_iter();
    let Some(first) = iter.next() else {
        return Err(IoError::read(path, format!("holds no {name}s")));
    };
    let (w, h) = (first.width, first.height);
    let ty = first.samples.sample_type();
    let mut samples = first.samples;
    let mut nz = 1;
    for page in iter {
        if (page.width, page.height) != (w, h) {
            return Err(IoError::format(
                path,
                format!(
                    "{name} {nz} is {}×{}, but {name} 0 is {w}×{h}",
                    page.width, page.height
                ),
            ));
        }
        if let Err(other) = samples.append(page.samples) {
            return Err(IoError::format(
                path,
                format!(
                    "{name} {nz} holds {} samples, but {name} 0 holds {ty}",
                    other.sample_type()
                ),
            ));
        }
        nz += 1;
    }
    let voxels = samples.into_x_fastest([w, h, nz], path)?;
    Ok((voxels, if nz == 1 { 2 } else { 3 }))
}

pub(super) fn read_png(path: &Path) -> Result<Page, IoError> {
    use ::image::{codecs::png::PngDecoder, ColorType, DynamicImage, ImageDecoder};
    let file = File::open(path).map_err(|e| IoError::read(path, e))?;
    let decoder = PngDecoder::new(BufReader::new(file)).map_err(|e| IoError::read(path, e))?;
    let colour = decoder.color_type();
    if colour != ColorType::L8 && colour != ColorType::L16 {
        return Err(IoError::format(
            path,
            format!("colour type {colour:?} is not supported: expected 8- or 16-bit greyscale"),
        ));
    }
    let (w, h) = decoder.dimensions();
    let image = DynamicImage::from_decoder(decoder).map_err(|e| IoError::read(path, e))?;
    let samples = match image {
        DynamicImage::ImageLuma8(buf) => Flat::U8(buf.into_raw()),
        DynamicImage::ImageLuma16(buf) => Flat::U16(buf.into_raw()),
        other => {
            return Err(IoError::format(
                path,
                format!(
                    "colour type {:?} is not supported: expected 8- or 16-bit greyscale",
                    other.color()
                ),
            ))
        }
    };
    Ok(Page {
        width: w as usize,
        height: h as usize,
        samples,
    })
}

pub(super) fn read_png_file(path: &Path) -> Result<(Voxels, usize), IoError> {
    stack(path, vec![read_png(path)?], "page")
}

/// Unpack 1-bit rows (most significant bit first, each row padded to a byte) into bools.
fn unpack_bits(packed: &[u8], width: usize, height: usize) -> Option<Vec<bool>> {
    let stride = width.div_ceil(8);
    if packed.len() < stride * height {
        return None;
    }
    let mut out = Vec::with_capacity(width * height);
    for row in packed.chunks_exact(stride).take(height) {
        out.extend((0..width).map(|x| row[x / 8] & (0x80 >> (x % 8)) != 0));
    }
    Some(out)
}

/// All pages of a TIFF file, and the voxel size its ImageJ metadata states.
pub(super) fn read_tiff_pages(path: &Path) -> Result<(Vec<Page>, Option<VoxelSize>), IoError> {
    use tiff::decoder::{Decoder, DecodingResult, Limits};
    use tiff::tags::Tag;
    use tiff::ColorType;
    let file = File::open(path).map_err(|e| IoError::read(path, e))?;
    let mut decoder = Decoder::new(BufReader::new(file))
        .map_err(|e| IoError::read(path, e))?
        .with_limits(Limits::unlimited());
    let description = match decoder.find_tag(Tag::ImageDescription) {
        Ok(Some(tiff::decoder::ifd::Value::Ascii(text))) => Some(text),
        _ => None,
    };
    let x_resolution = rational(decoder.find_tag(Tag::XResolution).ok().flatten());
    let y_resolution = rational(decoder.find_tag(Tag::YResolution).ok().flatten());
    let mut pages = Vec::new();
    loop {
        let page_no = pages.len();
        let at = |e: tiff::TiffError| IoError::read(path, format!("page {page_no}: {e}"));
        let colour = decoder.colortype().map_err(at)?;
        let (w, h) = decoder.dimensions().map_err(at)?;
        let (width, height) = (w as usize, h as usize);
        let unsupported = || {
            IoError::format(
                path,
                format!(
                    "page {page_no}: colour type {colour:?} is not supported: expected \
                     greyscale (1-bit, or 8 to 64-bit integer or float)"
                ),
            )
        };
        if !matches!(colour, ColorType::Gray(1 | 8 | 16 | 32 | 64)) {
            return Err(unsupported());
        }
        // The decoder inverts WhiteIsZero pages; tifffile writes bool pages as WhiteIsZero
        // with True stored as 1, so a 1-bit page is read as the bits stored.
        let white_is_zero = matches!(
            decoder.find_tag_unsigned::<u16>(Tag::PhotometricInterpretation),
            Ok(Some(0))
        );
        let samples = match decoder.read_image().map_err(at)? {
            DecodingResult::U8(v) if colour == ColorType::Gray(1) => {
                let bits = unpack_bits(&v, width, height).ok_or_else(|| {
                    IoError::read(path, format!("page {page_no}: short 1-bit image data"))
                })?;
                Flat::Bool(bits.into_iter().map(|b| b != white_is_zero).collect())
            }
            DecodingResult::U8(v) => Flat::U8(v),
            DecodingResult::U16(v) => Flat::U16(v),
            DecodingResult::U32(v) => Flat::U32(v),
            DecodingResult::U64(v) => Flat::U64(v),
            DecodingResult::I8(v) => Flat::I8(v),
            DecodingResult::I16(v) => Flat::I16(v),
            DecodingResult::I32(v) => Flat::I32(v),
            DecodingResult::I64(v) => Flat::I64(v),
            DecodingResult::F32(v) => Flat::F32(v),
            DecodingResult::F64(v) => Flat::F64(v),
            DecodingResult::F16(_) => return Err(unsupported()),
        };
        if samples.len() != width * height {
            return Err(IoError::read(
                path,
                format!(
                    "page {page_no}: decoded {} samples for {w}×{h}",
                    samples.len()
                ),
            ));
        }
        pages.push(Page {
            width,
            height,
            samples,
        });
        if !decoder.more_images() {
            break;
        }
        decoder
            .next_image()
            .map_err(|e| IoError::read(path, format!("page {}: {e}", pages.len())))?;
    }
    let voxel_size = description
        .as_deref()
        .and_then(|d| imagej_voxel_size(d, x_resolution, y_resolution));
    Ok((pages, voxel_size))
}

fn rational(value: Option<tiff::decoder::ifd::Value>) -> Option<f64> {
    match value? {
        tiff::decoder::ifd::Value::Rational(n, d) if d != 0 => Some(n as f64 / d as f64),
        _ => None,
    }
}

/// Metres per `unit` as ImageJ and tifffile write it; `None` for "pixel" and unknown units.
pub(super) fn unit_in_metres(unit: &str) -> Option<f64> {
    Some(
        match unit
            .trim()
            .trim_matches('"')
            .replace("\\u00B5", "µ")
            .to_lowercase()
            .as_str()
        {
            "m" | "meter" | "metre" | "meters" | "metres" => 1.0,
            "cm" => 1e-2,
            "mm" => 1e-3,
            "um" | "µm" | "μm" | "micron" | "microns" | "micrometer" | "micrometre" => 1e-6,
            "nm" => 1e-9,
            _ => return None,
        },
    )
}

/// The voxel size of an ImageJ TIFF: pixel width and height from the resolution tags (pixels
/// per unit), depth from `spacing=`, all in `unit=`. Only when the unit is a length.
fn imagej_voxel_size(description: &str, xres: Option<f64>, yres: Option<f64>) -> Option<VoxelSize> {
    let mut keys = std::collections::HashMap::new();
    for line in description.lines() {
        if let Some((k, v)) = line.split_once('=') {
            keys.insert(k.trim(), v.trim());
        }
    }
    keys.get("ImageJ")?;
    let metres = unit_in_metres(keys.get("unit")?)?;
    let x = 1.0 / xres.filter(|r| *r > 0.0)?;
    let y = yres.filter(|r| *r > 0.0).map_or(x, |r| 1.0 / r);
    let z = keys
        .get("spacing")
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(x);
    Some(VoxelSize {
        metres: [x * metres, y * metres, z * metres],
        from: "ImageJ metadata".into(),
    })
}

pub(super) fn read_tiff_file(path: &Path) -> Result<(Voxels, usize, Option<VoxelSize>), IoError> {
    let (pages, voxel_size) = read_tiff_pages(path)?;
    let (voxels, dim) = stack(path, pages, "page")?;
    Ok((voxels, dim, voxel_size))
}

/// Compare file names in natural order: digit runs compare by value (`s2 < s10`).
pub(super) fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i].is_ascii_digit() && b[j].is_ascii_digit() {
            let si = i;
            while i < a.len() && a[i].is_ascii_digit() {
                i += 1;
            }
            let sj = j;
            while j < b.len() && b[j].is_ascii_digit() {
                j += 1;
            }
            // Compare by value: strip leading zeros, then by length, then digit by digit.
            let na = trim_zeros(&a[si..i]);
            let nb = trim_zeros(&b[sj..j]);
            let ord = na.len().cmp(&nb.len()).then_with(|| na.cmp(nb));
            if ord != Ordering::Equal {
                return ord;
            }
        } else {
            let ord = a[i].cmp(&b[j]);
            if ord != Ordering::Equal {
                return ord;
            }
            i += 1;
            j += 1;
        }
    }
    (a.len() - i).cmp(&(b.len() - j)).then_with(|| a.cmp(b))
}

fn trim_zeros(digits: &[u8]) -> &[u8] {
    let start = digits
        .iter()
        .position(|&d| d != b'0')
        .unwrap_or(digits.len());
    &digits[start..]
}

/// The slice files of a folder (PNG or TIFF, not hidden), in natural order of their names.
fn slice_files(dir: &Path) -> Result<Vec<PathBuf>, IoError> {
    let entries = std::fs::read_dir(dir).map_err(|e| IoError::read(dir, e))?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| IoError::read(dir, e))?;
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || !path.is_file() {
            continue;
        }
        if matches!(extension(&path).as_str(), "png" | "tif" | "tiff") {
            files.push((name, path));
        }
    }
    files.sort_by(|a, b| natural_cmp(&a.0, &b.0));
    Ok(files.into_iter().map(|(_, p)| p).collect())
}

/// A folder of 2D slices, one z layer each, in natural order of their names.
pub(super) fn read_slice_folder(dir: &Path) -> Result<Voxels, IoError> {
    let files = slice_files(dir)?;
    if files.is_empty() {
        return Err(IoError::format(
            dir,
            "folder holds no .png, .tif or .tiff slices",
        ));
    }
    let mut pages = Vec::with_capacity(files.len());
    for file in &files {
        let page = match extension(file).as_str() {
            "png" => read_png(file)?,
            _ => {
                let (mut p, _) = read_tiff_pages(file)?;
                if p.len() != 1 {
                    return Err(IoError::format(
                        file,
                        format!("slice has {} pages, expected one 2D page", p.len()),
                    ));
                }
                p.remove(0)
            }
        };
        if let Some(first) = pages.first() {
            let first: &Page = first;
            if (page.width, page.height) != (first.width, first.height) {
                return Err(IoError::format(
                    file,
                    format!(
                        "slice is {}×{}, but the first slice {} is {}×{}",
                        page.width,
                        page.height,
                        files[0].display(),
                        first.width,
                        first.height
                    ),
                ));
            }
            if page.samples.sample_type() != first.samples.sample_type() {
                return Err(IoError::format(
                    file,
                    format!(
                        "slice holds {} samples, but the first slice {} holds {}",
                        page.samples.sample_type(),
                        files[0].display(),
                        first.samples.sample_type()
                    ),
                ));
            }
        }
        pages.push(page);
    }
    let n = pages.len();
    let (voxels, _) = stack(dir, pages, "slice")?;
    // One slice is still a z stack of one layer; the caller squeezes it to 2D.
    debug_assert_eq!(voxels.shape()[2], n);
    Ok(voxels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_unpack_most_significant_first_with_padded_rows() {
        // 10 wide: two bytes per row; rows 0b1000_0000 0b01.. and 0b0000_0001 0b10..
        let packed = [0x80, 0x40, 0x01, 0x80];
        let v = unpack_bits(&packed, 10, 2).unwrap();
        let on: Vec<usize> = (0..20).filter(|&i| v[i]).collect();
        assert_eq!(on, vec![0, 9, 17, 18]);
        assert!(unpack_bits(&packed[..3], 10, 2).is_none());
    }

    #[test]
    fn imagej_description_gives_the_voxel_size() {
        let d = "ImageJ=1.11a\nimages=8\nslices=8\nunit=micron\nspacing=2.5\nloop=false\n";
        let v = imagej_voxel_size(d, Some(0.5), Some(0.5)).unwrap();
        for (got, want) in v.metres.iter().zip([2e-6, 2e-6, 2.5e-6]) {
            assert!((got - want).abs() < 1e-20, "{:?}", v.metres);
        }
        let tifffile_unit = d.replace("micron", "\\u00B5m");
        assert!(imagej_voxel_size(&tifffile_unit, Some(0.5), None).is_some());
        assert!(imagej_voxel_size(&d.replace("micron", "pixel"), Some(0.5), None).is_none());
        assert!(imagej_voxel_size("not imagej", Some(0.5), None).is_none());
    }
}
