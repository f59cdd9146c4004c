//! MOTChallenge text, in and out (pure strings, no files): rows
//! `frame,id,bb_left,bb_top,bb_width,bb_height,conf,x,y,z` (Milan et al., "MOT16: A benchmark
//! for multi-object tracking", 2016), an optional embeddings side file (one comma-separated
//! row of floats per detection row, in the same order; an empty row means "no embedding"),
//! and [`run_tracker_on_sequence`], which runs [`DeepSort`] frame by frame like deep_sort's
//! `deep_sort_app.py`. The lead wires `tagalong track --detections FILE --out FILE`.

use crate::deepsort::{DeepSort, DeepSortConfig};
use serde::{Deserialize, Serialize};
use tagalong_core::{Detection, PixelBox, Stamp};
use thiserror::Error;

/// One MOTChallenge row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotRow {
    /// 1-based frame number.
    pub frame: u32,
    /// Track id (−1 for detections).
    pub id: i64,
    /// Box, px.
    pub bbox: PixelBox,
    /// Detector confidence (or the ground truth's "consider" flag).
    pub conf: f64,
    /// World coordinates (−1 when unused).
    pub world: [f64; 3],
}

/// Parse errors name the 1-based line and column.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MotError {
    #[error("line {line}, column {column}: {message}")]
    Parse {
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{detections} detection rows but {embeddings} embedding rows")]
    EmbeddingCount {
        detections: usize,
        embeddings: usize,
    },
    #[error("frames per second must be positive and finite, got {0}")]
    BadFps(f64),
    #[error("frame {frame}: {count} detections, more than the limit of {limit} per frame")]
    TooManyDetections {
        frame: u32,
        count: usize,
        limit: usize,
    },
}

/// Most detections in one frame [`run_tracker_on_sequence`] takes: the assignment's cost
/// matrices grow with tracks × detections (about 16 bytes each, twice), so 1000 keeps a
/// frame's matching to tens of MB. MOT17's busiest frames hold under 200 boxes.
pub const MAX_DETECTIONS_PER_FRAME: usize = 1000;

/// Longest embedding row [`parse_embeddings`] takes (re-ID embedders use 128–2048).
pub const MAX_EMBEDDING_DIM: usize = 4096;

fn field<T: std::str::FromStr>(
    s: &str,
    line: usize,
    column: usize,
    what: &str,
) -> Result<T, MotError> {
    s.trim().parse::<T>().map_err(|_| MotError::Parse {
        line,
        column,
        message: format!("expected {what}, found {:?}", s.trim()),
    })
}

/// Parse MOTChallenge rows (7 to 10 columns; blank lines and `#` comments skipped).
pub fn parse_mot(text: &str) -> Result<Vec<MotRow>, MotError> {
    let mut rows = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = l.split(',').collect();
        if cols.len() < 7 {
            return Err(MotError::Parse {
                line,
                column: cols.len() + 1,
                message: format!("expected at least 7 columns, found {}", cols.len()),
            });
        }
        let frame_f: f64 = field(cols[0], line, 1, "a frame number")?;
        if !(frame_f.is_finite()
            && frame_f >= 0.0
            && frame_f.fract() == 0.0
            && frame_f <= u32::MAX as f64)
        {
            return Err(MotError::Parse {
                line,
                column: 1,
                message: format!("bad frame number {frame_f}"),
            });
        }
        let id_f: f64 = field(cols[1], line, 2, "an id")?;
        if !(id_f.is_finite() && id_f.fract() == 0.0) {
            return Err(MotError::Parse {
                line,
                column: 2,
                message: format!("bad id {id_f}"),
            });
        }
        let mut v = [0.0f64; 5];
        for (k, name) in ["bb_left", "bb_top", "bb_width", "bb_height", "conf"]
            .iter()
            .enumerate()
        {
            v[k] = field(cols[2 + k], line, 3 + k, name)?;
        }
        // Boxes must be real boxes: finite corners, positive size (a NaN or negative box
        // would be dropped by the tracker without a word).
        for (k, name) in ["bb_left", "bb_top", "bb_width", "bb_height", "conf"]
            .iter()
            .enumerate()
        {
            let sized = k == 2 || k == 3;
            if !v[k].is_finite() || (sized && v[k] <= 0.0) {
                return Err(MotError::Parse {
                    line,
                    column: 3 + k,
                    message: format!(
                        "{name} must be a {}number, got {}",
                        if sized { "positive " } else { "finite " },
                        v[k]
                    ),
                });
            }
        }
        let mut world = [-1.0f64; 3];
        for (k, w) in world.iter_mut().enumerate() {
            if let Some(c) = cols.get(7 + k) {
                *w = field(c, line, 8 + k, "a number")?;
                if !w.is_finite() {
                    return Err(MotError::Parse {
                        line,
                        column: 8 + k,
                        message: format!("world coordinate must be a finite number, got {w}"),
                    });
                }
            }
        }
        rows.push(MotRow {
            frame: frame_f as u32,
            id: id_f as i64,
            bbox: PixelBox::from_tlwh(v[0], v[1], v[2], v[3]),
            conf: v[4],
            world,
        });
    }
    Ok(rows)
}

/// Parse the embeddings side file: one row per detection row; an empty row is `None`.
pub fn parse_embeddings(text: &str) -> Result<Vec<Option<Vec<f32>>>, MotError> {
    let mut out = Vec::new();
    let lines: Vec<&str> = text.lines().collect();
    for (i, raw) in lines.iter().enumerate() {
        let line = i + 1;
        let l = raw.trim();
        if l.is_empty() {
            // A final blank line is the file's newline, not a row.
            if i + 1 < lines.len() {
                out.push(None);
            }
            continue;
        }
        let mut v = Vec::new();
        for (c, s) in l.split(',').enumerate() {
            if c >= MAX_EMBEDDING_DIM {
                return Err(MotError::Parse {
                    line,
                    column: c + 1,
                    message: format!("more than {MAX_EMBEDDING_DIM} values in an embedding"),
                });
            }
            let x = field::<f32>(s, line, c + 1, "a float")?;
            if !x.is_finite() {
                return Err(MotError::Parse {
                    line,
                    column: c + 1,
                    message: format!("embedding values must be finite, got {x}"),
                });
            }
            v.push(x);
        }
        out.push(Some(v));
    }
    Ok(out)
}

/// Format rows as MOTChallenge text (one line per row, `\n`-terminated).
pub fn format_mot(rows: &[MotRow]) -> String {
    let mut s = String::new();
    for r in rows {
        let b = &r.bbox;
        s.push_str(&format!(
            "{},{},{:.2},{:.2},{:.2},{:.2},{},{},{},{}\n",
            r.frame,
            r.id,
            b.x_min,
            b.y_min,
            b.width(),
            b.height(),
            r.conf,
            r.world[0],
            r.world[1],
            r.world[2]
        ));
    }
    s
}

/// Run DeepSORT over a detection sequence at `fps` frames per second; returns one row per
/// confirmed track matched in each frame (its filtered box, conf 1), frames in order. Frames
/// with no detections between the first and last still advance the tracker.
pub fn run_tracker_on_sequence(
    detections: &[MotRow],
    embeddings: Option<&[Option<Vec<f32>>]>,
    config: DeepSortConfig,
    fps: f64,
) -> Result<Vec<MotRow>, MotError> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(MotError::BadFps(fps));
    }
    if let Some(e) = embeddings {
        if e.len() != detections.len() {
            return Err(MotError::EmbeddingCount {
                detections: detections.len(),
                embeddings: e.len(),
            });
        }
    }
    let mut order: Vec<usize> = (0..detections.len()).collect();
    order.sort_by_key(|&i| (detections[i].frame, i));
    let (Some(&first), Some(&last)) = (order.first(), order.last()) else {
        return Ok(Vec::new());
    };
    let mut ds = DeepSort::new(DeepSortConfig {
        frame_period: 1.0 / fps,
        ..config
    });
    let mut out = Vec::new();
    let mut k = 0;
    let last_frame = detections[last].frame;
    let mut next = Some(detections[first].frame);
    while let Some(mut frame) = next {
        // With no track alive an empty frame changes nothing (DeepSORT measures gaps from
        // the stamps), so skip to the next frame with detections: a file with frames 1 and
        // 4 294 967 295 takes two steps plus the few that let the first frame's tracks die,
        // not four billion.
        if ds.tracks().is_empty() && k < order.len() {
            frame = frame.max(detections[order[k]].frame);
        }
        next = (frame < last_frame).then(|| frame + 1);
        let count = order[k..]
            .iter()
            .take_while(|&&i| detections[i].frame == frame)
            .count();
        if count > MAX_DETECTIONS_PER_FRAME {
            return Err(MotError::TooManyDetections {
                frame,
                count,
                limit: MAX_DETECTIONS_PER_FRAME,
            });
        }
        let mut dets = Vec::with_capacity(count);
        while k < order.len() && detections[order[k]].frame == frame {
            let r = &detections[order[k]];
            dets.push(Detection {
                bbox: r.bbox,
                score: r.conf,
                class_id: 0,
                embedding: embeddings.and_then(|e| e[order[k]].clone()),
            });
            k += 1;
        }
        ds.step(Stamp(frame as f64 / fps), &dets);
        for t in ds
            .tracks()
            .iter()
            .filter(|t| t.is_confirmed() && t.time_since_update == 0)
        {
            out.push(MotRow {
                frame,
                id: t.id as i64,
                bbox: t.bbox(),
                conf: 1.0,
                world: [-1.0; 3],
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_formats_round_trip() {
        let text = "# comment\n1,-1,10,20,30,60,0.9,-1,-1,-1\n\n2,-1,12.5,20,30,60,0.8\n";
        let rows = parse_mot(text).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1].bbox, PixelBox::from_tlwh(12.5, 20.0, 30.0, 60.0));
        assert_eq!(rows[1].world, [-1.0; 3]);
        let again = parse_mot(&format_mot(&rows)).unwrap();
        assert_eq!(again, rows);
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = parse_mot("1,-1,10,20,30,60,0.9\n2,-1,10,abc,30,60,0.9\n").unwrap_err();
        assert_eq!(
            e,
            MotError::Parse {
                line: 2,
                column: 4,
                message: "expected bb_top, found \"abc\"".into()
            }
        );
        assert!(matches!(
            parse_mot("1,2,3\n"),
            Err(MotError::Parse {
                line: 1,
                column: 4,
                ..
            })
        ));
        assert!(matches!(
            parse_mot("1.5,-1,0,0,1,1,1\n"),
            Err(MotError::Parse {
                line: 1,
                column: 1,
                ..
            })
        ));
        let e = parse_embeddings("0.1,0.2\n0.3,x\n").unwrap_err();
        assert!(matches!(
            e,
            MotError::Parse {
                line: 2,
                column: 2,
                ..
            }
        ));
        assert_eq!(parse_embeddings("0.5,0.5\n\n1,0\n").unwrap().len(), 3);
    }

    #[test]
    fn runs_deepsort_over_a_sequence() {
        // One box moving right for 10 frames, frame 5 missing.
        let mut text = String::new();
        for f in (1..=10).filter(|&f| f != 5) {
            text.push_str(&format!("{f},-1,{},100,40,120,0.9,-1,-1,-1\n", 100 + 5 * f));
        }
        let dets = parse_mot(&text).unwrap();
        let emb: Vec<Option<Vec<f32>>> = dets.iter().map(|_| Some(vec![1.0, 0.0])).collect();
        let rows =
            run_tracker_on_sequence(&dets, Some(&emb), DeepSortConfig::default(), 30.0).unwrap();
        assert!(!rows.is_empty());
        assert!(rows.iter().all(|r| r.id == rows[0].id), "one id throughout");
        assert_eq!(rows.first().unwrap().frame, 3, "confirmed at the third hit");
        assert!(
            run_tracker_on_sequence(&dets, Some(&emb[1..]), DeepSortConfig::default(), 30.0)
                .is_err()
        );
    }
}
