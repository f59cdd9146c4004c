//! Decoding the occupancy images map_server accepts: PGM (binary P5 and ASCII P2, maxval up
//! to 255) and PNG (8-bit after expansion; gray, gray+alpha, RGB, RGBA; colour channels are
//! averaged, as map_server does). Errors are plain strings; the caller adds file and image.

/// A decoded image, one `T` per pixel (what the caller's pixel function made of it), rows
/// from the top as stored in the file. Decoding never holds more than the file, the output
/// cells and (for PNG) one 8-bit frame, so memory is bounded by `max_pixels` × 5 bytes plus
/// the file.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Raster<T> {
    pub width: usize,
    pub height: usize,
    /// Row-major from the top row.
    pub cells: Vec<T>,
}

/// What the caller is told about each pixel: the mean of its colour channels in
/// `0..=maxval`, the largest sample value (255 for PNG), and whether it is fully opaque.
pub(crate) type PixelFn<'a, T> = &'a mut dyn FnMut(f64, f64, bool) -> T;

/// Decode a PGM or PNG image of at most `max_pixels` pixels (larger headers are refused
/// before anything is allocated), turning each pixel into a `T` with `pixel`.
pub(crate) fn decode<T>(
    bytes: &[u8],
    max_pixels: usize,
    pixel: PixelFn<'_, T>,
) -> Result<Raster<T>, String> {
    if bytes.starts_with(b"P5") {
        decode_pgm(bytes, true, max_pixels, pixel)
    } else if bytes.starts_with(b"P2") {
        decode_pgm(bytes, false, max_pixels, pixel)
    } else if bytes.starts_with(&[0x89, b'P', b'N', b'G']) {
        decode_png(bytes, max_pixels, pixel)
    } else if bytes.is_empty() {
        Err("image file is empty".to_string())
    } else {
        Err("unsupported image format (expected PGM P5/P2 or PNG)".to_string())
    }
}

fn check_size(width: usize, height: usize, max_pixels: usize) -> Result<usize, String> {
    if width == 0 || height == 0 {
        return Err(format!("zero-size image ({width}×{height})"));
    }
    width
        .checked_mul(height)
        .filter(|&n| n <= max_pixels)
        .ok_or_else(|| {
            format!("image too large ({width}×{height} pixels; the limit is {max_pixels} pixels)")
        })
}

/// Reads whitespace-separated header tokens, skipping `#` comments (Netpbm rules).
struct Tokens<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Tokens<'a> {
    fn skip_space(&mut self) {
        while self.pos < self.b.len() {
            match self.b[self.pos] {
                b'#' => {
                    while self.pos < self.b.len()
                        && self.b[self.pos] != b'\n'
                        && self.b[self.pos] != b'\r'
                    {
                        self.pos += 1;
                    }
                }
                c if c.is_ascii_whitespace() => self.pos += 1,
                _ => break,
            }
        }
    }

    fn next_uint(&mut self, what: &str) -> Result<usize, String> {
        self.skip_space();
        let start = self.pos;
        while self.pos < self.b.len() && self.b[self.pos].is_ascii_digit() {
            self.pos += 1;
        }
        if start == self.pos {
            return Err(if self.pos >= self.b.len() {
                format!("PGM header ends before the {what}")
            } else {
                format!("PGM header: {what} is not a number")
            });
        }
        // Digits only, so parse can fail only on overflow.
        std::str::from_utf8(&self.b[start..self.pos])
            .ok()
            .and_then(|s| s.parse::<usize>().ok())
            .ok_or_else(|| format!("PGM header: {what} is too large"))
    }
}

fn decode_pgm<T>(
    bytes: &[u8],
    binary: bool,
    max_pixels: usize,
    pixel: PixelFn<'_, T>,
) -> Result<Raster<T>, String> {
    let mut t = Tokens { b: bytes, pos: 2 };
    let width = t.next_uint("width")?;
    let height = t.next_uint("height")?;
    let maxval = t.next_uint("maxval")?;
    if width == 0 || height == 0 {
        return Err(format!("zero-size image ({width}×{height})"));
    }
    if maxval == 0 || maxval > 255 {
        return Err(format!(
            "unsupported PGM maxval {maxval} (expected 1..=255)"
        ));
    }
    let n = check_size(width, height, max_pixels)?;
    let m = maxval as f64;
    let cells: Vec<T> = if binary {
        // Exactly one whitespace byte separates maxval from the raster.
        if t.pos >= bytes.len() || !bytes[t.pos].is_ascii_whitespace() {
            return Err(format!(
                "image size mismatch: header says {width}×{height} ({n} bytes) but no pixel data follows"
            ));
        }
        let data = &bytes[t.pos + 1..];
        if data.len() < n {
            return Err(format!(
                "image size mismatch: header says {width}×{height} ({n} bytes) but only {} bytes follow",
                data.len()
            ));
        }
        data[..n]
            .iter()
            .map(|&v| pixel(v as f64, m, true))
            .collect()
    } else {
        // Every ASCII value takes at least two bytes, so the file bounds the allocation.
        let mut out = Vec::with_capacity(n.min(bytes.len() / 2 + 1));
        for k in 0..n {
            t.skip_space();
            if t.pos >= bytes.len() {
                return Err(format!(
                    "image size mismatch: header says {width}×{height} ({n} values) but only {k} values follow"
                ));
            }
            let v = t.next_uint("pixel value")?;
            if v > maxval {
                return Err(format!("pixel value {v} exceeds maxval {maxval}"));
            }
            out.push(pixel(v as f64, m, true));
        }
        out
    };
    Ok(Raster {
        width,
        height,
        cells,
    })
}

/// A `PLTE` chunk must hold 1–256 whole RGB triples (PNG spec §11.2.3). The `png` crate
/// (0.17) expands a palette of another length by slicing past its end and panics, whatever the
/// chunk's CRC says; so the chunks are walked here first and such a palette is an error.
fn check_png_palette(bytes: &[u8]) -> Result<(), String> {
    const SIGNATURE: usize = 8;
    let mut at = SIGNATURE;
    while let Some(head) = bytes.get(at..at + 8) {
        let len = u32::from_be_bytes([head[0], head[1], head[2], head[3]]) as usize;
        let kind = &head[4..8];
        if kind == b"PLTE" && (len == 0 || !len.is_multiple_of(3) || len > 3 * 256) {
            return Err(format!(
                "PNG: PLTE chunk of {len} bytes (a palette is 1–256 RGB triples, 3 bytes each)"
            ));
        }
        if kind == b"IEND" {
            break;
        }
        // Length, type, data, CRC; a length past the end leaves the rest to the decoder.
        match at.checked_add(12).and_then(|a| a.checked_add(len)) {
            Some(next) => at = next,
            None => break,
        }
    }
    Ok(())
}

fn decode_png<T>(
    bytes: &[u8],
    max_pixels: usize,
    pixel: PixelFn<'_, T>,
) -> Result<Raster<T>, String> {
    check_png_palette(bytes)?;
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    // Palette and low bit depths expand to 8-bit, 16-bit samples are stripped to 8.
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder.read_info().map_err(|e| format!("PNG: {e}"))?;
    let (w, h) = (reader.info().width as usize, reader.info().height as usize);
    let n = check_size(w, h, max_pixels)?;
    // At most 4 bytes a pixel after normalising to 8-bit colour.
    let size = reader.output_buffer_size();
    if size > n.saturating_mul(4) {
        return Err(format!("PNG: frame of {size} bytes for {w}×{h} pixels"));
    }
    let mut buf = vec![0u8; size];
    let frame = reader
        .next_frame(&mut buf)
        .map_err(|e| format!("PNG: {e}"))?;
    let (color, depth) = reader.output_color_type();
    if depth != png::BitDepth::Eight {
        return Err(format!(
            "PNG: unsupported bit depth {depth:?} after expansion"
        ));
    }
    let (channels, colour, has_alpha) = match color {
        png::ColorType::Grayscale => (1, 1, false),
        png::ColorType::GrayscaleAlpha => (2, 1, true),
        png::ColorType::Rgb => (3, 3, false),
        png::ColorType::Rgba => (4, 3, true),
        png::ColorType::Indexed => return Err("PNG: palette image was not expanded".to_string()),
    };
    let line = frame.line_size;
    if line < w * channels || buf.len() < line * h {
        return Err("PNG: decoded frame is shorter than its header says".to_string());
    }
    let mut cells = Vec::with_capacity(n);
    for row in 0..h {
        let r = &buf[row * line..row * line + w * channels];
        for px in r.chunks_exact(channels) {
            let sum: u32 = px[..colour].iter().map(|&c| c as u32).sum();
            let opaque = !has_alpha || px[channels - 1] == 255;
            cells.push(pixel(sum as f64 / colour as f64, 255.0, opaque));
        }
    }
    Ok(Raster {
        width: w,
        height: h,
        cells,
    })
}

/// Encode 8-bit gray rows (top first) as binary PGM, as map_saver writes it.
pub(crate) fn encode_pgm(
    width: usize,
    height: usize,
    rows_top_first: &[u8],
    comment: &str,
) -> Vec<u8> {
    let header = format!("P5\n# {comment}\n{width} {height}\n255\n");
    let mut out = Vec::with_capacity(header.len() + rows_top_first.len());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(rows_top_first);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A decoded image as values and opacity, for the tests.
    #[derive(Debug, PartialEq)]
    struct GrayImage {
        value: Vec<f64>,
        opaque: Vec<bool>,
    }

    fn decode(bytes: &[u8]) -> Result<GrayImage, String> {
        let r = super::decode(bytes, 1 << 20, &mut |v, _, o| (v, o))?;
        Ok(GrayImage {
            value: r.cells.iter().map(|c| c.0).collect(),
            opaque: r.cells.iter().map(|c| c.1).collect(),
        })
    }

    #[test]
    fn pgm_p5_and_p2_decode_to_the_same_pixels() {
        let p5 = encode_pgm(3, 2, &[0, 128, 255, 254, 205, 1], "test");
        let p2 = b"P2\n# c\n3 2\n255\n0 128 255\n254 205 1\n";
        let a = decode(&p5).unwrap();
        let b = decode(p2).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.value, vec![0.0, 128.0, 255.0, 254.0, 205.0, 1.0]);
    }

    #[test]
    fn truncated_pgm_is_an_image_size_mismatch() {
        let mut p5 = encode_pgm(4, 4, &[0; 16], "t");
        p5.truncate(p5.len() - 3);
        let e = decode(&p5).unwrap_err();
        assert!(e.starts_with("image size mismatch"), "{e}");
        let e = decode(b"P2 2 2 255 1 2 3").unwrap_err();
        assert!(e.starts_with("image size mismatch"), "{e}");
    }

    #[test]
    fn zero_size_and_bad_maxval_are_rejected() {
        assert!(decode(b"P5 0 3 255\n").unwrap_err().contains("zero-size"));
        assert!(decode(b"P5 1 1 65535\n\0\0")
            .unwrap_err()
            .contains("maxval"));
        assert!(decode(b"GIF89a").unwrap_err().contains("unsupported"));
    }

    fn png_bytes(color: png::ColorType, w: u32, h: u32, data: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, w, h);
            enc.set_color(color);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().unwrap();
            wr.write_image_data(data).unwrap();
        }
        out
    }

    #[test]
    fn png_rgb_is_averaged_and_alpha_marks_transparency() {
        let rgb = png_bytes(png::ColorType::Rgb, 2, 1, &[30, 60, 90, 255, 255, 255]);
        let img = decode(&rgb).unwrap();
        assert_eq!(img.value, vec![60.0, 255.0]);
        assert_eq!(img.opaque, vec![true, true]);
        let rgba = png_bytes(png::ColorType::Rgba, 2, 1, &[0, 0, 0, 255, 9, 9, 9, 128]);
        let img = decode(&rgba).unwrap();
        assert_eq!(img.value, vec![0.0, 9.0]);
        assert_eq!(img.opaque, vec![true, false]);
        let gray = png_bytes(png::ColorType::Grayscale, 1, 2, &[7, 250]);
        assert_eq!(decode(&gray).unwrap().value, vec![7.0, 250.0]);
    }
}
