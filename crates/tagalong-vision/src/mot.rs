//! MOTChallenge text output: one line per box,
//! `frame,id,bb_left,bb_top,bb_width,bb_height,conf,-1,-1,-1`, frames counted from 1.

use std::fmt::Write;

use tagalong_core::PixelBox;

/// One MOTChallenge line (without the newline).
pub fn mot_line(frame: usize, id: u64, b: &PixelBox, conf: f64) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "{frame},{id},{:.2},{:.2},{:.2},{:.2},{conf:.4},-1,-1,-1",
        b.x_min,
        b.y_min,
        b.width(),
        b.height()
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mot_line_uses_top_left_width_height() {
        let b = PixelBox::from_tlwh(10.0, 20.0, 30.0, 40.0);
        assert_eq!(
            mot_line(1, 7, &b, 0.5),
            "1,7,10.00,20.00,30.00,40.00,0.5000,-1,-1,-1"
        );
    }
}
