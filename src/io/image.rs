//! Segmented grey-level images: reading every supported input into a [`RawImage`], and
//! writing TIFF stacks and PNGs (for sample images and tests).
//!
//! Inputs ([`ImageSource`]):
//! - `*.png`: one 2D image;
//! - `*.tif`, `*.tiff`: 2D if it has one page, 3D (pages are z) if it has several;
//! - a folder of numbered 2D slices (PNG or TIFF), in natural order of their names
//!   (`s2` before `s10`), each slice one z layer;
//! - `file.h5:/dataset/path` (or `.hdf5:`): an HDF5 dataset of `u8` or `u16` with shape
//!   `(nz, ny, nx)` or `(ny, nx)`;
//! - a raw file of little-endian samples, x fastest, with dimensions given by the caller.
//!
//! Only 8- and 16-bit greyscale is accepted; colour images are rejected with their colour
//! type. Rows of a 2D image are y (row 0 is y = 0); pages and slices are z.

use super::{atomic_write, IoError};
use std::cmp::Ordering;
use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

/// A grey-level image, x fastest, then y, then z.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RawImage {
    /// `[nx, ny]` or `[nx, ny, nz]` (voxels).
    pub dims: Vec<usize>,
    /// Grey values, `dims.iter().product()` of them, x fastest.
    pub data: Vec<u16>,
    /// Bits per sample of the source: 8 or 16.
    pub bits: u8,
}

impl RawImage {
    /// Number of dimensions (2 or 3).
    pub fn dim(&self) -> usize {
        self.dims.len()
    }

    /// Number of voxels (pixels in 2D).
    pub fn n_voxels(&self) -> usize {
        self.dims.iter().product()
    }

    /// Linear index of voxel `(x, y, z)` (`z` is ignored for a 2D image).
    pub fn index(&self, x: usize, y: usize, z: usize) -> usize {
        let nx = self.dims[0];
        let ny = self.dims[1];
        if self.dims.len() == 2 {
            x + nx * y
        } else {
            x + nx * (y + ny * z)
        }
    }

    /// Check the invariants (2 or 3 non-zero dims, data length, bits), as a message.
    fn check(&self) -> Result<(), String> {
        if !(2..=3).contains(&self.dims.len()) {
            return Err(format!(
                "image has {} dimensions {:?}, expected 2 or 3",
                self.dims.len(),
                self.dims
            ));
        }
        if self.dims.contains(&0) {
            return Err(format!("image dimensions {:?} contain a zero", self.dims));
        }
        if self.data.len() != self.n_voxels() {
            return Err(format!(
                "image data has {} values, dims {:?} need {}",
                self.data.len(),
                self.dims,
                self.n_voxels()
            ));
        }
        if self.bits != 8 && self.bits != 16 {
            return Err(format!("image bits = {}, expected 8 or 16", self.bits));
        }
        Ok(())
    }
}

/// Sample type of a raw file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RawDtype {
    /// One byte per sample.
    U8,
    /// Two bytes per sample, little endian.
    U16,
}

impl RawDtype {
    /// Bytes per sample.
    pub fn bytes(self) -> usize {
        match self {
            RawDtype::U8 => 1,
            RawDtype::U16 => 2,
        }
    }

    /// Name on the command line and in configs (`u8`, `u16`).
    pub fn name(self) -> &'static str {
        match self {
            RawDtype::U8 => "u8",
            RawDtype::U16 => "u16",
        }
    }

    /// Parse `u8` or `u16`.
    pub fn parse(text: &str) -> Option<Self> {
        match text.trim().to_ascii_lowercase().as_str() {
            "u8" | "uint8" => Some(RawDtype::U8),
            "u16" | "uint16" => Some(RawDtype::U16),
            _ => None,
        }
    }
}

/// Where an image comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ImageSource {
    /// A PNG, a TIFF (one or more pages), a folder of slices, or `file.h5:/dataset`.
    File(PathBuf),
    /// A headerless little-endian file, x fastest, with dims `[nx, ny]` or `[nx, ny, nz]`.
    Raw {
        path: PathBuf,
        dims: Vec<usize>,
        dtype: RawDtype,
    },
}

/// Read an image from `source`. Errors name the file and what is wrong with it.
pub fn read_image(source: &ImageSource) -> Result<RawImage, IoError> {
    match source {
        ImageSource::Raw { path, dims, dtype } => read_raw(path, dims, *dtype),
        ImageSource::File(path) => {
            if let Some((file, dataset)) = split_hdf5_path(path) {
                return read_hdf5(&file, &dataset, path);
            }
            if path.is_dir() {
                return read_slice_folder(path);
            }
            if !path.exists() {
                return Err(IoError::read(path, "no such file or directory"));
            }
            match extension(path).as_str() {
                "png" => {
                    let page = read_png(path)?;
                    Ok(RawImage {
                        dims: vec![page.width, page.height],
                        data: page.data,
                        bits: page.bits,
                    })
                }
                "tif" | "tiff" => read_tiff_file(path),
                "h5" | "hdf5" => Err(IoError::format(
                    path,
                    "an HDF5 image needs the dataset: give it as FILE.h5:/path/to/dataset",
                )),
                ext => Err(IoError::format(
                    path,
                    format!(
                        "unknown image type `.{ext}`: expected .png, .tif/.tiff, a folder of \
                         slices, FILE.h5:/dataset, or a raw file with dims and dtype"
                    ),
                )),
            }
        }
    }
}

/// Lower-case extension of `path` ("" if none).
fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

/// Split `file.h5:/dataset` into the file and the dataset path, if `path` has that form.
fn split_hdf5_path(path: &Path) -> Option<(PathBuf, String)> {
    let text = path.to_str()?;
    let lower = text.to_ascii_lowercase();
    let cut = [".h5:", ".hdf5:"]
        .iter()
        .filter_map(|pat| lower.find(pat).map(|i| i + pat.len() - 1))
        .min()?;
    Some((PathBuf::from(&text[..cut]), text[cut + 1..].to_string()))
}

/// One 2D page: `width × height` samples, row-major (x fastest).
struct Page {
    width: usize,
    height: usize,
    bits: u8,
    data: Vec<u16>,
}

fn read_raw(path: &Path, dims: &[usize], dtype: RawDtype) -> Result<RawImage, IoError> {
    if !(2..=3).contains(&dims.len()) || dims.contains(&0) {
        return Err(IoError::format(
            path,
            format!("raw dims {dims:?} must be 2 or 3 non-zero sizes (X,Y[,Z])"),
        ));
    }
    let expected = dims
        .iter()
        .try_fold(dtype.bytes(), |acc, &d| acc.checked_mul(d))
        .ok_or_else(|| IoError::format(path, format!("raw dims {dims:?} are too large")))?;
    let meta = std::fs::metadata(path).map_err(|e| IoError::read(path, e))?;
    if meta.is_dir() {
        return Err(IoError::read(path, "is a directory, expected a raw file"));
    }
    if meta.len() != expected as u64 {
        return Err(IoError::format(
            path,
            format!(
                "raw file size is {} bytes, but dims {dims:?} of {} need {expected} bytes",
                meta.len(),
                dtype.name()
            ),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| IoError::read(path, e))?;
    if bytes.len() != expected {
        return Err(IoError::format(
            path,
            format!(
                "raw file size is {} bytes, expected {expected}",
                bytes.len()
            ),
        ));
    }
    let (data, bits) = match dtype {
        RawDtype::U8 => (bytes.iter().map(|&b| b as u16).collect(), 8),
        RawDtype::U16 => (
            bytes
                .chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]))
                .collect(),
            16,
        ),
    };
    Ok(RawImage {
        dims: dims.to_vec(),
        data,
        bits,
    })
}

fn read_png(path: &Path) -> Result<Page, IoError> {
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
    let (width, height) = (w as usize, h as usize);
    let image = DynamicImage::from_decoder(decoder).map_err(|e| IoError::read(path, e))?;
    let (bits, data) = match image {
        DynamicImage::ImageLuma8(buf) => (8, buf.into_raw().into_iter().map(u16::from).collect()),
        DynamicImage::ImageLuma16(buf) => (16, buf.into_raw()),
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
        width,
        height,
        bits,
        data,
    })
}

/// All pages of a TIFF file.
fn read_tiff_pages(path: &Path) -> Result<Vec<Page>, IoError> {
    use tiff::decoder::{Decoder, DecodingResult, Limits};
    use tiff::ColorType;
    let file = File::open(path).map_err(|e| IoError::read(path, e))?;
    let mut decoder = Decoder::new(BufReader::new(file))
        .map_err(|e| IoError::read(path, e))?
        .with_limits(Limits::unlimited());
    let mut pages = Vec::new();
    loop {
        let page_no = pages.len();
        let colour = decoder
            .colortype()
            .map_err(|e| IoError::read(path, format!("page {page_no}: {e}")))?;
        let bits = match colour {
            ColorType::Gray(8) => 8,
            ColorType::Gray(16) => 16,
            other => {
                return Err(IoError::format(
                    path,
                    format!(
                        "page {page_no}: colour type {other:?} is not supported: expected 8- or \
                         16-bit greyscale"
                    ),
                ))
            }
        };
        let (w, h) = decoder
            .dimensions()
            .map_err(|e| IoError::read(path, format!("page {page_no}: {e}")))?;
        let data = match decoder
            .read_image()
            .map_err(|e| IoError::read(path, format!("page {page_no}: {e}")))?
        {
            DecodingResult::U8(v) => v.into_iter().map(u16::from).collect(),
            DecodingResult::U16(v) => v,
            _ => {
                return Err(IoError::format(
                    path,
                    format!(
                        "page {page_no}: sample format is not unsigned integer: expected 8- or \
                         16-bit unsigned greyscale"
                    ),
                ))
            }
        };
        let page = Page {
            width: w as usize,
            height: h as usize,
            bits,
            data,
        };
        if page.data.len() != page.width * page.height {
            return Err(IoError::read(
                path,
                format!(
                    "page {page_no}: decoded {} samples for {w}×{h}",
                    page.data.len()
                ),
            ));
        }
        pages.push(page);
        if !decoder.more_images() {
            break;
        }
        decoder
            .next_image()
            .map_err(|e| IoError::read(path, format!("page {}: {e}", pages.len())))?;
    }
    Ok(pages)
}

fn read_tiff_file(path: &Path) -> Result<RawImage, IoError> {
    let pages = read_tiff_pages(path)?;
    let Some(first) = pages.first() else {
        return Err(IoError::read(path, "TIFF has no pages"));
    };
    let (width, height, bits) = (first.width, first.height, first.bits);
    for (k, page) in pages.iter().enumerate() {
        if (page.width, page.height) != (width, height) {
            return Err(IoError::format(
                path,
                format!(
                    "page {k} is {}×{}, but page 0 is {width}×{height}",
                    page.width, page.height
                ),
            ));
        }
        if page.bits != bits {
            return Err(IoError::format(
                path,
                format!(
                    "page {k} has {} bits per sample, but page 0 has {bits}",
                    page.bits
                ),
            ));
        }
    }
    let nz = pages.len();
    let dims = if nz == 1 {
        vec![width, height]
    } else {
        vec![width, height, nz]
    };
    let mut data = Vec::with_capacity(width * height * nz);
    for page in pages {
        data.extend(page.data);
    }
    Ok(RawImage { dims, data, bits })
}

/// Compare file names in natural order: digit runs compare by value (`s2 < s10`).
fn natural_cmp(a: &str, b: &str) -> Ordering {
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

fn read_slice_folder(dir: &Path) -> Result<RawImage, IoError> {
    let files = slice_files(dir)?;
    if files.is_empty() {
        return Err(IoError::format(
            dir,
            "folder holds no .png, .tif or .tiff slices",
        ));
    }
    let mut dims: Option<(usize, usize, u8)> = None;
    let mut data = Vec::new();
    for file in &files {
        let page = match extension(file).as_str() {
            "png" => read_png(file)?,
            _ => {
                let mut pages = read_tiff_pages(file)?;
                if pages.len() != 1 {
                    return Err(IoError::format(
                        file,
                        format!("slice has {} pages, expected one 2D page", pages.len()),
                    ));
                }
                pages.remove(0)
            }
        };
        match dims {
            None => dims = Some((page.width, page.height, page.bits)),
            Some((w, h, bits)) => {
                if (page.width, page.height) != (w, h) {
                    return Err(IoError::format(
                        file,
                        format!(
                            "slice is {}×{}, but the first slice {} is {w}×{h}",
                            page.width,
                            page.height,
                            files[0].display()
                        ),
                    ));
                }
                if page.bits != bits {
                    return Err(IoError::format(
                        file,
                        format!(
                            "slice has {} bits per sample, but the first slice {} has {bits}",
                            page.bits,
                            files[0].display()
                        ),
                    ));
                }
            }
        }
        data.extend(page.data);
    }
    let (w, h, bits) = dims.unwrap_or((0, 0, 8));
    Ok(RawImage {
        dims: vec![w, h, files.len()],
        data,
        bits,
    })
}

/// Read `dataset` from the HDF5 file `file`; `shown` is the path as the user gave it.
fn read_hdf5(file: &Path, dataset: &str, shown: &Path) -> Result<RawImage, IoError> {
    use hdf5::types::{IntSize, TypeDescriptor};
    if dataset.trim().is_empty() {
        return Err(IoError::format(
            shown,
            "no dataset after `:` (expected FILE.h5:/path/to/dataset)",
        ));
    }
    if !file.is_file() {
        return Err(IoError::read(file, "no such file"));
    }
    let h5 = hdf5::File::open(file)
        .map_err(|e| IoError::read(file, format!("not an HDF5 file ({e})")))?;
    let ds = h5
        .dataset(dataset)
        .map_err(|e| IoError::format(file, format!("no dataset `{dataset}` ({e})")))?;
    let shape = ds.shape();
    if !(2..=3).contains(&shape.len()) || shape.contains(&0) {
        return Err(IoError::format(
            file,
            format!("dataset `{dataset}` has shape {shape:?}, expected (nz, ny, nx) or (ny, nx)"),
        ));
    }
    let dtype = ds.dtype().and_then(|t| t.to_descriptor()).map_err(|e| {
        IoError::format(file, format!("dataset `{dataset}`: unreadable type ({e})"))
    })?;
    let read_err = |e: hdf5::Error| IoError::read(file, format!("dataset `{dataset}`: {e}"));
    let (data, bits) = match dtype {
        TypeDescriptor::Unsigned(IntSize::U1) => (
            ds.read_raw::<u8>()
                .map_err(read_err)?
                .into_iter()
                .map(u16::from)
                .collect(),
            8,
        ),
        TypeDescriptor::Unsigned(IntSize::U2) => (ds.read_raw::<u16>().map_err(read_err)?, 16),
        other => {
            return Err(IoError::format(
                file,
                format!("dataset `{dataset}` has type {other}, expected uint8 or uint16"),
            ))
        }
    };
    let dims: Vec<usize> = shape.iter().rev().copied().collect();
    let image = RawImage { dims, data, bits };
    image
        .check()
        .map_err(|m| IoError::format(file, format!("dataset `{dataset}`: {m}")))?;
    Ok(image)
}

/// Write `image` as a TIFF: one page for a 2D image, one page per z layer for 3D
/// (8- or 16-bit greyscale after `image.bits`). Atomic.
pub fn write_tiff_stack(path: &Path, image: &RawImage) -> Result<(), IoError> {
    use tiff::encoder::{colortype, TiffEncoder};
    image.check().map_err(|m| IoError::write(path, m))?;
    let (nx, ny) = (image.dims[0], image.dims[1]);
    let (w, h) = page_size(path, nx, ny)?;
    let bytes8 = to_u8(path, image)?;
    atomic_write(path, |tmp| {
        let file = File::create(tmp).map_err(|e| IoError::write(path, e))?;
        let mut encoder =
            TiffEncoder::new(BufWriter::new(file)).map_err(|e| IoError::write(path, e))?;
        let page_len = nx * ny;
        for k in 0..image.n_voxels() / page_len {
            let range = k * page_len..(k + 1) * page_len;
            let result = match &bytes8 {
                Some(b) => encoder.write_image::<colortype::Gray8>(w, h, &b[range]),
                None => encoder.write_image::<colortype::Gray16>(w, h, &image.data[range]),
            };
            result.map_err(|e| IoError::write(path, format!("page {k}: {e}")))?;
        }
        Ok(())
    })
}

/// Write a 2D `image` as a greyscale PNG (8- or 16-bit after `image.bits`). Atomic.
pub fn write_png(path: &Path, image: &RawImage) -> Result<(), IoError> {
    use ::image::{GrayImage, ImageBuffer, ImageFormat, Luma};
    image.check().map_err(|m| IoError::write(path, m))?;
    if image.dim() != 2 {
        return Err(IoError::write(
            path,
            format!("PNG holds a 2D image, not dims {:?}", image.dims),
        ));
    }
    let (w, h) = page_size(path, image.dims[0], image.dims[1])?;
    let bytes8 = to_u8(path, image)?;
    atomic_write(path, |tmp| {
        let result = match bytes8 {
            Some(b) => {
                GrayImage::from_raw(w, h, b).map(|buf| buf.save_with_format(tmp, ImageFormat::Png))
            }
            None => ImageBuffer::<Luma<u16>, Vec<u16>>::from_raw(w, h, image.data.clone())
                .map(|buf| buf.save_with_format(tmp, ImageFormat::Png)),
        };
        match result {
            Some(Ok(())) => Ok(()),
            Some(Err(e)) => Err(IoError::write(path, e)),
            None => Err(IoError::write(path, "image buffer does not match its size")),
        }
    })
}

fn page_size(path: &Path, nx: usize, ny: usize) -> Result<(u32, u32), IoError> {
    match (u32::try_from(nx), u32::try_from(ny)) {
        (Ok(w), Ok(h)) => Ok((w, h)),
        _ => Err(IoError::write(
            path,
            format!("page size {nx}×{ny} is too large"),
        )),
    }
}

/// The samples as bytes for an 8-bit image (`None` for 16-bit); errors on values above 255.
fn to_u8(path: &Path, image: &RawImage) -> Result<Option<Vec<u8>>, IoError> {
    if image.bits == 16 {
        return Ok(None);
    }
    image
        .data
        .iter()
        .map(|&v| u8::try_from(v))
        .collect::<Result<Vec<u8>, _>>()
        .map(Some)
        .map_err(|_| IoError::write(path, "8-bit image holds a value above 255"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(dims: &[usize], bits: u8) -> RawImage {
        let n: usize = dims.iter().product();
        let modulus = if bits == 8 { 256 } else { 65536 };
        let data = (0..n).map(|i| ((i * 37 + 11) % modulus) as u16).collect();
        RawImage {
            dims: dims.to_vec(),
            data,
            bits,
        }
    }

    #[test]
    fn png_round_trip_8_and_16_bit() {
        let dir = tempfile::tempdir().unwrap();
        for bits in [8, 16] {
            let img = sample(&[5, 3], bits);
            let path = dir.path().join(format!("img{bits}.png"));
            write_png(&path, &img).unwrap();
            let back = read_image(&ImageSource::File(path)).unwrap();
            assert_eq!(back, img);
        }
    }

    #[test]
    fn rows_are_y() {
        let dir = tempfile::tempdir().unwrap();
        // 3 wide, 2 tall: pixel (x=2, y=1) is the last one in row-major order.
        let img = RawImage {
            dims: vec![3, 2],
            data: vec![0, 0, 0, 0, 0, 9],
            bits: 8,
        };
        let path = dir.path().join("r.png");
        write_png(&path, &img).unwrap();
        let back = read_image(&ImageSource::File(path)).unwrap();
        assert_eq!(back.data[back.index(2, 1, 0)], 9);
    }

    #[test]
    fn tiff_single_page_is_2d_and_multi_page_is_3d() {
        let dir = tempfile::tempdir().unwrap();
        let img2 = sample(&[4, 3], 16);
        let p2 = dir.path().join("a.tif");
        write_tiff_stack(&p2, &img2).unwrap();
        assert_eq!(read_image(&ImageSource::File(p2)).unwrap(), img2);

        let img3 = sample(&[4, 3, 5], 8);
        let p3 = dir.path().join("b.tiff");
        write_tiff_stack(&p3, &img3).unwrap();
        let back = read_image(&ImageSource::File(p3)).unwrap();
        assert_eq!(back, img3);
        assert!(!dir.path().join("b.tiff.tmp").exists());
    }

    #[test]
    fn folder_of_slices_in_natural_order() {
        let dir = tempfile::tempdir().unwrap();
        let nz = 12;
        let mut expected: Vec<u16> = Vec::new();
        for z in 0..nz {
            let data: Vec<u16> = (0..6).map(|i| (z * 10 + i) as u16).collect();
            expected.extend(&data);
            let slice = RawImage {
                dims: vec![3, 2],
                data,
                bits: 8,
            };
            // Mixed formats and unpadded numbers: lexical order would put 10 before 2.
            let name = if z % 2 == 0 {
                format!("slice_{z}.png")
            } else {
                format!("slice_{z}.tif")
            };
            if z % 2 == 0 {
                write_png(&dir.path().join(name), &slice).unwrap();
            } else {
                write_tiff_stack(&dir.path().join(name), &slice).unwrap();
            }
        }
        std::fs::write(dir.path().join("notes.txt"), "ignored").unwrap();
        let img = read_image(&ImageSource::File(dir.path().to_path_buf())).unwrap();
        assert_eq!(img.dims, vec![3, 2, nz]);
        assert_eq!(img.data, expected);

        // A slice of another size is named in the error.
        write_png(&dir.path().join("slice_12.png"), &sample(&[4, 2], 8)).unwrap();
        let err = read_image(&ImageSource::File(dir.path().to_path_buf())).unwrap_err();
        assert!(err.to_string().contains("slice_12.png"), "{err}");
        assert!(err.to_string().contains("4×2"), "{err}");
    }

    #[test]
    fn natural_order() {
        let mut names = vec!["s10.png", "s2.png", "s1.png", "s002.png", "t0.png", "s.png"];
        names.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            names,
            vec!["s.png", "s1.png", "s002.png", "s2.png", "s10.png", "t0.png"]
        );
    }

    #[test]
    fn raw_files_check_their_size() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v.raw");
        let values: Vec<u16> = (0..24).map(|i| i * 1000).collect();
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(&path, &bytes).unwrap();
        let src = ImageSource::Raw {
            path: path.clone(),
            dims: vec![2, 3, 4],
            dtype: RawDtype::U16,
        };
        let img = read_image(&src).unwrap();
        assert_eq!(img.dims, vec![2, 3, 4]);
        assert_eq!(img.data, values);
        assert_eq!(img.bits, 16);

        let src = ImageSource::Raw {
            path: path.clone(),
            dims: vec![2, 3, 5],
            dtype: RawDtype::U16,
        };
        let msg = read_image(&src).unwrap_err().to_string();
        assert!(
            msg.contains("v.raw") && msg.contains("48") && msg.contains("60"),
            "{msg}"
        );

        let src = ImageSource::Raw {
            path: path.clone(),
            dims: vec![6, 8],
            dtype: RawDtype::U8,
        };
        let img = read_image(&src).unwrap();
        assert_eq!(img.bits, 8);
        assert_eq!(img.data[2], bytes[2] as u16);
    }

    #[test]
    fn hdf5_datasets() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("vol.h5");
        {
            let f = hdf5::File::create(&path).unwrap();
            let g = f.create_group("scan").unwrap();
            let v3: Vec<u8> = (0..24).map(|i| i as u8).collect();
            g.new_dataset::<u8>()
                .shape((4, 3, 2))
                .create("seg")
                .unwrap()
                .write_raw(&v3)
                .unwrap();
            let v2: Vec<u16> = (0..6).map(|i| 1000 * i as u16).collect();
            f.new_dataset::<u16>()
                .shape((3, 2))
                .create("slice")
                .unwrap()
                .write_raw(&v2)
                .unwrap();
            f.new_dataset::<f32>()
                .shape((3, 2))
                .create("float")
                .unwrap();
        }
        let src = |ds: &str| ImageSource::File(PathBuf::from(format!("{}:{ds}", path.display())));
        let img = read_image(&src("/scan/seg")).unwrap();
        assert_eq!(img.dims, vec![2, 3, 4]);
        assert_eq!(img.bits, 8);
        // C order (nz, ny, nx): x is fastest, so the data keeps its order.
        assert_eq!(img.data[img.index(1, 2, 3)], 23);
        let img = read_image(&src("/slice")).unwrap();
        assert_eq!(
            (img.dims.clone(), img.bits, img.data[img.index(1, 2, 0)]),
            (vec![2, 3], 16, 5000)
        );

        let msg = read_image(&src("/float")).unwrap_err().to_string();
        assert!(msg.contains("vol.h5") && msg.contains("float32"), "{msg}");
        let msg = read_image(&src("/nope")).unwrap_err().to_string();
        assert!(msg.contains("vol.h5") && msg.contains("/nope"), "{msg}");
        let missing = ImageSource::File(dir.path().join("missing.h5:/x"));
        let msg = read_image(&missing).unwrap_err().to_string();
        assert!(msg.contains("missing.h5"), "{msg}");
    }

    #[test]
    fn colour_missing_and_corrupt_files_are_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let rgb = dir.path().join("rgb.png");
        ::image::RgbImage::new(2, 2).save(&rgb).unwrap();
        let msg = read_image(&ImageSource::File(rgb)).unwrap_err().to_string();
        assert!(msg.contains("rgb.png") && msg.contains("Rgb8"), "{msg}");

        let rgb_tif = dir.path().join("rgb.tif");
        ::image::RgbImage::new(2, 2).save(&rgb_tif).unwrap();
        let msg = read_image(&ImageSource::File(rgb_tif))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("rgb.tif") && msg.contains("RGB"), "{msg}");

        let missing = dir.path().join("nothing.png");
        let msg = read_image(&ImageSource::File(missing))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("nothing.png"), "{msg}");

        // A truncated PNG and TIFF.
        let good = dir.path().join("good.png");
        write_png(&good, &sample(&[64, 64], 16)).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let bad = dir.path().join("bad.png");
        std::fs::write(&bad, &bytes[..bytes.len() / 2]).unwrap();
        let msg = read_image(&ImageSource::File(bad)).unwrap_err().to_string();
        assert!(msg.contains("bad.png"), "{msg}");
        let good = dir.path().join("good.tif");
        write_tiff_stack(&good, &sample(&[64, 64, 3], 16)).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let bad = dir.path().join("bad.tif");
        std::fs::write(&bad, &bytes[..bytes.len() / 2]).unwrap();
        let msg = read_image(&ImageSource::File(bad)).unwrap_err().to_string();
        assert!(msg.contains("bad.tif"), "{msg}");

        let other = dir.path().join("x.jpg");
        std::fs::write(&other, b"x").unwrap();
        let msg = read_image(&ImageSource::File(other))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("x.jpg") && msg.contains(".jpg"), "{msg}");
    }

    #[test]
    fn writers_reject_bad_images() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.png");
        assert!(write_png(&path, &sample(&[2, 2, 2], 8)).is_err());
        let bad = RawImage {
            dims: vec![2, 2],
            data: vec![300, 0, 0, 0],
            bits: 8,
        };
        assert!(write_png(&path, &bad).is_err());
        let short = RawImage {
            dims: vec![2, 2],
            data: vec![0; 3],
            bits: 8,
        };
        assert!(write_tiff_stack(&dir.path().join("w.tif"), &short).is_err());
        assert!(!path.exists());
    }
}
