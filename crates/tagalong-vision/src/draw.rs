//! Annotating frames: box outlines and small digit labels, drawn straight into the pixels
//! (no font files; a 3×5 bitmap digit font).

use image::{Rgb, RgbImage};
use tagalong_core::PixelBox;

/// 3×5 bitmaps of 0–9, one row per 3 bits (MSB left).
const DIGITS: [[u8; 5]; 10] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 1, 1],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
];

/// A distinct, stable colour per identity (golden-ratio hue steps).
pub fn colour_for(id: u64) -> Rgb<u8> {
    let h = (id as f64 * 0.618_033_988_75).fract() * 6.0;
    let x = (1.0 - ((h % 2.0) - 1.0).abs()) * 255.0;
    let (r, g, b) = match h as u32 {
        0 => (255.0, x, 0.0),
        1 => (x, 255.0, 0.0),
        2 => (0.0, 255.0, x),
        3 => (0.0, x, 255.0),
        4 => (x, 0.0, 255.0),
        _ => (255.0, 0.0, x),
    };
    Rgb([r as u8, g as u8, b as u8])
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

/// Draws the outline of `b`, `thickness` px wide, clipped to the image; skips non-finite boxes.
pub fn draw_box(img: &mut RgbImage, b: &PixelBox, colour: Rgb<u8>, thickness: u32) {
    if !b.is_finite() {
        return;
    }
    let (x0, y0) = (b.x_min.round() as i64, b.y_min.round() as i64);
    let (x1, y1) = (b.x_max.round() as i64, b.y_max.round() as i64);
    let (w, h) = (img.width() as i64, img.height() as i64);
    for t in 0..thickness as i64 {
        for x in x0.max(-1)..=x1.min(w) {
            put(img, x, y0 + t, colour);
            put(img, x, y1 - t, colour);
        }
        for y in y0.max(-1)..=y1.min(h) {
            put(img, x0 + t, y, colour);
            put(img, x1 - t, y, colour);
        }
    }
}

/// Writes `n` in digits with their top-left at `(x, y)`, each bitmap pixel `scale` px.
pub fn draw_number(img: &mut RgbImage, n: u64, x: i64, y: i64, colour: Rgb<u8>, scale: i64) {
    for (k, ch) in n.to_string().bytes().enumerate() {
        let glyph = DIGITS[(ch - b'0') as usize];
        let gx = x + k as i64 * 4 * scale;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            put(
                                img,
                                gx + col * scale + dx,
                                y + row as i64 * scale + dy,
                                colour,
                            );
                        }
                    }
                }
            }
        }
    }
}

/// A labelled box: outline plus the number (track id, or score in percent) above it.
pub fn annotate(img: &mut RgbImage, b: &PixelBox, label: u64, colour: Rgb<u8>) {
    draw_box(img, b, colour, 2);
    if b.is_finite() {
        let y = (b.y_min.round() as i64 - 17).max(0);
        draw_number(img, label, b.x_min.round() as i64 + 2, y, colour, 3);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drawing_off_image_or_nan_never_panics() {
        let mut img = RgbImage::new(20, 10);
        let c = colour_for(3);
        annotate(
            &mut img,
            &PixelBox::new(-50.0, -50.0, 500.0, 500.0),
            12345,
            c,
        );
        annotate(&mut img, &PixelBox::new(f64::NAN, 0.0, 5.0, 5.0), 1, c);
        draw_box(&mut img, &PixelBox::new(2.0, 2.0, 8.0, 8.0), c, 1);
        assert_eq!(*img.get_pixel(2, 5), c);
        assert_eq!(*img.get_pixel(5, 5), Rgb([0, 0, 0]));
    }
}
