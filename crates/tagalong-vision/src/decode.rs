//! Decoding a YOLOv8 head and class-aware non-maximum suppression. Pure functions of the
//! output tensor; hostile values (NaN, inf, negative sizes) are skipped, never trusted.

use tagalong_core::PixelBox;

use crate::error::{Result, VisionError};
use crate::tensor::Tensor;

/// One box before NMS, in model-input pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub bbox: PixelBox,
    pub score: f32,
    pub class_id: u32,
}

/// Checks an output is `[1, 4 + nc, N]` and returns `(nc, N)`.
pub fn yolov8_layout(output: &Tensor) -> Result<(usize, usize)> {
    match output.shape.as_slice() {
        &[1, c, n] if c > 4 && n > 0 => Ok((c - 4, n)),
        _ => Err(VisionError::BadOutputShape {
            expected: "[1, 4 + classes, anchors] (YOLOv8 head)".into(),
            got: output.shape.clone(),
        }),
    }
}

/// Reads every anchor of a YOLOv8 output `[1, 4 + nc, N]` (rows: centre x, centre y, width,
/// height, then one sigmoid score per class) and keeps, per anchor, its best class when that
/// score reaches `score_threshold` (Ultralytics' single-label `non_max_suppression`).
pub fn decode_yolov8(output: &Tensor, score_threshold: f32) -> Result<Vec<Candidate>> {
    let (nc, n) = yolov8_layout(output)?;
    let row = |r: usize| &output.data[r * n..(r + 1) * n];
    let (cx, cy, w, h) = (row(0), row(1), row(2), row(3));
    let mut out = Vec::new();
    for a in 0..n {
        let mut best = (f32::NEG_INFINITY, 0u32);
        for c in 0..nc {
            let s = output.data[(4 + c) * n + a];
            if s.is_finite() && s > best.0 {
                best = (s, c as u32);
            }
        }
        let (score, class_id) = best;
        if score < score_threshold || !score.is_finite() {
            continue;
        }
        let (x, y, bw, bh) = (cx[a] as f64, cy[a] as f64, w[a] as f64, h[a] as f64);
        let bbox = PixelBox::new(x - 0.5 * bw, y - 0.5 * bh, x + 0.5 * bw, y + 0.5 * bh);
        if !bbox.is_finite() || bw <= 0.0 || bh <= 0.0 {
            continue;
        }
        out.push(Candidate {
            bbox,
            score,
            class_id,
        });
    }
    Ok(out)
}

/// Greedy NMS within each class: boxes of different classes never suppress each other. Ties
/// in score keep the earlier anchor, so the result is deterministic. At most `max_keep` boxes,
/// best first.
pub fn nms_class_aware(
    mut cands: Vec<Candidate>,
    iou_threshold: f64,
    max_keep: usize,
) -> Vec<Candidate> {
    // stable sort: equal scores keep anchor order
    cands.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<Candidate> = Vec::new();
    for c in cands {
        if kept.len() >= max_keep {
            break;
        }
        let suppressed = kept
            .iter()
            .any(|k| k.class_id == c.class_id && k.bbox.iou(&c.bbox) > iou_threshold);
        if !suppressed {
            kept.push(c);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Builds a `[1, 4 + nc, N]` head from `(cx, cy, w, h, scores)` anchors.
    fn head(anchors: &[(f32, f32, f32, f32, Vec<f32>)]) -> Tensor {
        let nc = anchors[0].4.len();
        let n = anchors.len();
        let mut data = vec![0.0; (4 + nc) * n];
        for (a, (x, y, w, h, s)) in anchors.iter().enumerate() {
            for (r, v) in [*x, *y, *w, *h]
                .into_iter()
                .chain(s.iter().copied())
                .enumerate()
            {
                data[r * n + a] = v;
            }
        }
        Tensor::new(vec![1, 4 + nc, n], data).unwrap()
    }

    #[test]
    fn decode_reads_centre_size_and_best_class() {
        let t = head(&[
            (100.0, 50.0, 20.0, 40.0, vec![0.1, 0.9]),
            (5.0, 5.0, 2.0, 2.0, vec![0.1, 0.2]),
        ]);
        let c = decode_yolov8(&t, 0.25).unwrap();
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].class_id, 1);
        assert_eq!(c[0].bbox, PixelBox::new(90.0, 30.0, 110.0, 70.0));
    }

    #[test]
    fn wrong_output_shape_is_a_typed_error() {
        for shape in [vec![1, 4, 10], vec![2, 6, 10], vec![1, 6], vec![1, 6, 0]] {
            let t = Tensor::zeros(shape.clone());
            assert!(
                matches!(
                    decode_yolov8(&t, 0.1),
                    Err(VisionError::BadOutputShape { .. })
                ),
                "{shape:?}"
            );
        }
    }

    #[test]
    fn nms_suppresses_within_a_class_only() {
        let b = PixelBox::new(0.0, 0.0, 10.0, 10.0);
        let b2 = PixelBox::new(1.0, 0.0, 11.0, 10.0);
        let cands = vec![
            Candidate {
                bbox: b,
                score: 0.9,
                class_id: 0,
            },
            Candidate {
                bbox: b2,
                score: 0.8,
                class_id: 0,
            },
            Candidate {
                bbox: b2,
                score: 0.7,
                class_id: 1,
            },
        ];
        let kept = nms_class_aware(cands, 0.45, 100);
        assert_eq!(kept.len(), 2);
        assert_eq!((kept[0].score, kept[1].class_id), (0.9, 1));
    }

    proptest! {
        #[test]
        fn decode_never_panics_and_skips_non_finite(
            vals in proptest::collection::vec(
                prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(-1.0f32), 0.0f32..700.0], 6 * 16)
        ) {
            let t = Tensor::new(vec![1, 6, 16], vals).unwrap();
            let c = decode_yolov8(&t, 0.25).unwrap();
            for k in nms_class_aware(c, 0.45, 300) {
                prop_assert!(k.bbox.is_finite() && k.score.is_finite() && k.score >= 0.25);
                prop_assert!(k.bbox.width() > 0.0 && k.bbox.height() > 0.0);
            }
        }

        #[test]
        fn nms_output_has_no_same_class_overlap(
            boxes in proptest::collection::vec((0.0f64..100.0, 0.0f64..100.0, 1.0f64..50.0, 0.0f32..1.0, 0u32..2), 0..40)
        ) {
            let cands: Vec<_> = boxes.iter().map(|&(x, y, s, score, class_id)| Candidate {
                bbox: PixelBox::new(x, y, x + s, y + s), score, class_id }).collect();
            let kept = nms_class_aware(cands, 0.5, 1000);
            for (i, a) in kept.iter().enumerate() {
                for b in &kept[i + 1..] {
                    prop_assert!(a.class_id != b.class_id || a.bbox.iou(&b.bbox) <= 0.5);
                    prop_assert!(a.score >= b.score);
                }
            }
        }
    }
}
