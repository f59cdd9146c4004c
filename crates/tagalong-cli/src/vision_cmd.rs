//! The vision commands: `detect`, `track --images`, `models fetch`. A thin adapter over
//! tagalong-vision (detector, embedder, frames, model cache) and the tracker's DeepSORT:
//! arguments, the TOML config, progress bars and output files here, algorithms in the
//! libraries.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use tagalong_core::Stamp;
use tagalong_tracking::deepsort::{DeepSort, DeepSortConfig};
use tagalong_vision::frames::{is_video, list_images, load_rgb, save_rgb, RgbImage, VideoFrames};
use tagalong_vision::models::{self, ModelCache};
use tagalong_vision::mot::mot_line;
use tagalong_vision::{
    draw, BackendKind, Backpressure, CameraJob, CameraOutput, CameraWorker, Detector,
    DetectorConfig, Embedder, EmbedderConfig, Networks, PersonDetection,
};

/// Everything vision reads from one TOML file; every field optional (defaults in code).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VisionConfig {
    pub detector: DetectorConfig,
    pub embedder: EmbedderConfig,
    pub tracker: DeepSortConfig,
}

impl VisionConfig {
    pub fn load(path: Option<&Path>) -> anyhow::Result<Self> {
        match path {
            None => Ok(Self::default()),
            Some(p) => {
                let text = crate::checks::read_text("--config", p)?;
                toml::from_str(&text).with_context(|| format!("--config {}: parsing", p.display()))
            }
        }
    }
}

/// Options shared by `detect` and `track`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ModelOptions {
    /// YOLOv8-format ONNX detector (default: the fetched one in the cache).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Inference backend: `ort` (ONNX Runtime) or `tract`.
    #[arg(long)]
    pub backend: Option<BackendKind>,
    /// Intra-op threads.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Let ONNX Runtime's idle threads spin-wait (faster on idle cores, slower on shared ones).
    #[arg(long)]
    pub spin_wait: bool,
    /// Minimum class score, [0, 1].
    #[arg(long)]
    pub score: Option<f32>,
    /// Input side of the fetched detector's build to run: 640 (as published), 480 or 416.
    #[arg(long)]
    pub input_size: Option<u32>,
    /// Precision of the fetched detector's build: `float32` or `int8` (made at fetch time).
    #[arg(long)]
    pub precision: Option<tagalong_vision::Precision>,
    /// TOML file overriding `[detector]`, `[embedder]`, `[tracker]` defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

impl ModelOptions {
    pub(crate) fn resolve(&self) -> anyhow::Result<VisionConfig> {
        if let Some(s) = self.score {
            crate::checks::finite_in("--score", f64::from(s), 0.0, 1.0, false)?;
        }
        if let Some(t) = self.threads {
            crate::checks::count_in("--threads", t as u64, 1)?;
        }
        let mut c = VisionConfig::load(self.config.as_deref())?;
        if let Some(m) = &self.model {
            c.detector.model = Some(m.clone());
        }
        if let Some(b) = self.backend {
            c.detector.backend = b;
            c.embedder.backend = b;
        }
        if self.spin_wait {
            c.detector.spin_wait = true;
            c.embedder.spin_wait = true;
        }
        if let Some(t) = self.threads {
            c.detector.threads = t;
            c.embedder.threads = t;
        }
        if let Some(s) = self.score {
            c.detector.score_threshold = s;
        }
        if let Some(n) = self.input_size {
            c.detector.input_size = n;
        }
        if let Some(p) = self.precision {
            c.detector.precision = p;
        }
        // The same ranges for values that came from the configuration file.
        let origin = self
            .config
            .as_ref()
            .map_or("defaults".to_string(), |p| p.display().to_string());
        let score = f64::from(c.detector.score_threshold);
        if !(score.is_finite() && (0.0..=1.0).contains(&score)) {
            bail!(
                "{origin}: detector.score_threshold = {score}: must be a finite number in [0, 1]"
            );
        }
        let iou = c.detector.iou_threshold;
        if !(iou.is_finite() && (0.0..=1.0).contains(&iou)) {
            bail!("{origin}: detector.iou_threshold = {iou}: must be a finite number in [0, 1]");
        }
        Ok(c)
    }
}

#[derive(Debug, Clone, clap::Args)]
pub struct DetectArgs {
    #[command(flatten)]
    pub models: ModelOptions,
    /// Image files or folders of images.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Output folder: `detections.json` and annotated images.
    #[arg(long)]
    pub out: PathBuf,
}

/// What tracking a video or image folder does besides detecting (`track --images`'s
/// flags): the embedder, how many frames, whether annotated frames are written.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ImageTrackOptions {
    /// Appearance embedder ONNX (default: the fetched MobileNetV2).
    #[arg(long)]
    pub embedder_model: Option<PathBuf>,
    /// Stop after this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Do not write annotated frames.
    #[arg(long)]
    pub no_frames: bool,
}

/// `track --images` as [`run_track_images`] runs it.
#[derive(Debug, Clone)]
pub struct TrackImagesArgs {
    pub models: ModelOptions,
    /// Folder of frames (in name order), or a video file (decoded by `ffmpeg`).
    pub images: PathBuf,
    /// Output folder: `tracks.txt` (MOTChallenge), `summary.json`, `frames/`.
    pub out: PathBuf,
    /// Frame rate of an image folder, Hz (videos use their own).
    pub fps: f64,
    pub tracking: ImageTrackOptions,
}

#[derive(Debug, Clone, clap::Args)]
pub struct ModelsFetchArgs {
    /// Cache folder (default `$TAGALONG_CACHE` or `~/.cache/tagalong`).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Redo every step even when its output exists.
    #[arg(long)]
    pub force: bool,
    /// Also fetch the test photos and video, and write the reference outputs the tests use.
    #[arg(long)]
    pub test_assets: bool,
    /// Python interpreter for the conversion step (fetch time only).
    #[arg(long, default_value = "python3")]
    pub python: String,
}

fn progress(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    if let Ok(style) = ProgressStyle::with_template(&format!(
        "{what} {{bar:40}} {{pos}}/{{len}} [{{elapsed}} < {{eta}}] {{msg}}"
    )) {
        bar.set_style(style);
    }
    bar
}

#[derive(Debug, Serialize)]
struct ImageDetections {
    image: PathBuf,
    width: u32,
    height: u32,
    /// Detector wall time for this image (preprocess + inference + decode), ms.
    latency_ms: f64,
    detections: Vec<PersonDetection>,
}

fn save_annotated(img: &RgbImage, path: &Path) -> anyhow::Result<()> {
    Ok(save_rgb(img, path)?)
}

pub fn run_detect(args: &DetectArgs) -> anyhow::Result<()> {
    let config = args.models.resolve()?;
    let cache = ModelCache::from_env();
    crate::checks::prepare_out_dir("--out", &args.out)?;
    let files = list_images(&args.images)?;
    if files.is_empty() {
        bail!("no images found in {:?}", args.images);
    }
    let mut detector = Detector::new(config.detector, &cache)?;
    let bar = progress(files.len() as u64, "detect");
    let mut results = Vec::new();
    for f in &files {
        let mut img = load_rgb(f)?;
        let t0 = Instant::now();
        let dets = detector.detect(&img)?;
        let latency_ms = t0.elapsed().as_secs_f64() * 1e3;
        for d in &dets {
            draw::annotate(
                &mut img,
                &d.bbox,
                (d.score * 100.0).round() as u64,
                draw::colour_for(d.class_id as u64),
            );
        }
        let stem = f.file_stem().and_then(|s| s.to_str()).unwrap_or("image");
        save_annotated(&img, &args.out.join(format!("{stem}_det.png")))?;
        bar.set_message(format!("{stem}: {} people, {latency_ms:.0} ms", dets.len()));
        results.push(ImageDetections {
            image: f.clone(),
            width: img.width(),
            height: img.height(),
            latency_ms,
            detections: dets,
        });
        bar.inc(1);
    }
    bar.finish();
    let json = args.out.join("detections.json");
    std::fs::write(&json, serde_json::to_string_pretty(&results)?)?;
    for r in &results {
        println!(
            "{}: {} people ({:.0} ms)",
            r.image.display(),
            r.detections.len(),
            r.latency_ms
        );
    }
    println!("wrote {}", json.display());
    Ok(())
}

/// What `track` reports in `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct TrackSummary {
    pub frames: usize,
    pub backend: String,
    /// Whole loop (decode + detect + embed + track + write), frames per second.
    pub fps: f64,
    pub detect_ms_mean: f64,
    pub embed_ms_mean: f64,
    pub track_ms_mean: f64,
    pub detections_per_frame: f64,
    /// Confirmed identities over the run.
    pub tracks: usize,
    /// Frames each confirmed identity was reported in: mean, median, max.
    pub track_length_mean: f64,
    pub track_length_median: f64,
    pub track_length_max: usize,
    /// Confirmed identities reported in more than 50 frames (5 s of vtest.avi).
    pub tracks_over_50_frames: usize,
    /// Frames from an identity's first to its last report, inclusive (gaps counted): mean,
    /// median, max.
    pub track_span_mean: f64,
    pub track_span_median: f64,
    pub track_span_max: usize,
    /// Reading + decoding a frame, and drawing + writing outputs, ms per frame.
    pub read_ms_mean: f64,
    pub write_ms_mean: f64,
    /// Frames each confirmed identity was reported in, ascending.
    pub track_lengths: Vec<usize>,
}

/// Mean, median (upper) and max of a sorted list; zeros when empty.
fn mean_median_max(sorted: &[usize]) -> (f64, f64, usize) {
    if sorted.is_empty() {
        return (0.0, 0.0, 0);
    }
    let mean = sorted.iter().sum::<usize>() as f64 / sorted.len() as f64;
    (
        mean,
        sorted[sorted.len() / 2] as f64,
        sorted[sorted.len() - 1],
    )
}

enum Source {
    Images(Vec<PathBuf>, usize),
    Video(VideoFrames),
}

impl Source {
    fn next(&mut self) -> anyhow::Result<Option<RgbImage>> {
        match self {
            Source::Images(files, i) => {
                let Some(f) = files.get(*i) else {
                    return Ok(None);
                };
                *i += 1;
                Ok(Some(load_rgb(f)?))
            }
            Source::Video(v) => Ok(v.next_frame()?),
        }
    }
}

/// What `track` accumulates over the frames for its summary.
#[derive(Default)]
struct TrackReport {
    /// Frames each confirmed identity was reported in.
    lengths: std::collections::BTreeMap<u64, usize>,
    /// First and last frame each identity was reported in.
    spans: std::collections::BTreeMap<u64, (usize, usize)>,
    t_det: f64,
    t_emb: f64,
    t_trk: f64,
    n_dets: usize,
    t_read: f64,
    t_write: f64,
}

pub fn run_track_images(args: &TrackImagesArgs) -> anyhow::Result<()> {
    let mut config = args.models.resolve()?;
    crate::checks::prepare_out_dir("--out", &args.out)?;
    if let Some(m) = &args.tracking.embedder_model {
        config.embedder.model = Some(m.clone());
    }
    let cache = ModelCache::from_env();
    let (mut source, fps, total) = if is_video(&args.images) {
        let v = VideoFrames::open(&args.images)?;
        let fps = v.fps.unwrap_or(args.fps);
        let n = v.frame_count;
        (Source::Video(v), fps, n)
    } else {
        let files = list_images(std::slice::from_ref(&args.images))?;
        let n = files.len() as u64;
        (Source::Images(files, 0), args.fps, Some(n))
    };
    if !(fps.is_finite() && fps > 0.0) {
        bail!("frame rate must be positive, got {fps}");
    }
    let total = total.map(|n| args.tracking.max_frames.map_or(n, |m| n.min(m as u64)));
    let frames_dir = args.out.join("frames");
    if !args.tracking.no_frames {
        std::fs::create_dir_all(&frames_dir)
            .with_context(|| format!("--out: creating {}", frames_dir.display()))?;
    }
    let backend = config.detector.backend.name().to_string();
    let detector = Detector::new(config.detector, &cache)?;
    let embedder = Embedder::new(config.embedder, &cache)?;
    config.tracker.frame_period = 1.0 / fps;
    let mut tracker = DeepSort::new(config.tracker);
    let mot_path = args.out.join("tracks.txt");
    let mut mot = std::io::BufWriter::new(
        std::fs::File::create(&mot_path)
            .with_context(|| format!("--out: creating {}", mot_path.display()))?,
    );
    let bar = progress(total.unwrap_or(0), "track");
    let mut report = TrackReport::default();
    // The networks run on their own thread; reading the next frame, tracking, drawing and
    // writing overlap them. Every frame is processed, in order (Backpressure::Block).
    let worker = CameraWorker::spawn(
        Networks {
            detector,
            embedder: Some(embedder),
        },
        2,
        Backpressure::Block,
    );
    let start = Instant::now();
    let mut frame = 0usize;
    let mut handle = |out: CameraOutput, report: &mut TrackReport| -> anyhow::Result<()> {
        let t2 = Instant::now();
        let dets = out.detections();
        // Stamps from the frame index: the capture time, not the processing time.
        tracker.step(out.stamp, &dets);
        let t3 = Instant::now();
        report.t_det += out.detect_s;
        report.t_emb += out.embed_s;
        report.t_trk += (t3 - t2).as_secs_f64();
        report.n_dets += dets.len();
        let frame = out.seq as usize;
        let mut img = out.image;
        for tr in tracker
            .tracks()
            .iter()
            .filter(|t| t.is_confirmed() && t.time_since_update == 0)
        {
            let score = tr
                .matched_detection
                .and_then(|i| dets.get(i))
                .map_or(1.0, |d| d.score);
            writeln!(mot, "{}", mot_line(frame, tr.id, &tr.last_box, score))?;
            *report.lengths.entry(tr.id).or_default() += 1;
            report.spans.entry(tr.id).or_insert((frame, frame)).1 = frame;
            if !args.tracking.no_frames {
                draw::annotate(&mut img, &tr.last_box, tr.id, draw::colour_for(tr.id));
            }
        }
        if !args.tracking.no_frames {
            save_annotated(&img, &frames_dir.join(format!("{frame:06}.jpg")))?;
        }
        report.t_write += t3.elapsed().as_secs_f64();
        bar.set_message(format!(
            "{} people, {} tracks",
            dets.len(),
            report.lengths.len()
        ));
        bar.inc(1);
        Ok(())
    };
    while args.tracking.max_frames.is_none_or(|m| frame < m) {
        let t_start = Instant::now();
        let Some(img) = source.next()? else { break };
        frame += 1;
        report.t_read += t_start.elapsed().as_secs_f64();
        worker.submit(CameraJob {
            seq: frame as u64,
            stamp: Stamp((frame - 1) as f64 / fps),
            image: img,
        });
        while let Some(out) = worker.try_next() {
            handle(out?, &mut report)?;
        }
    }
    worker.close();
    while let Some(out) = worker.next() {
        handle(out?, &mut report)?;
    }
    drop(handle);
    let TrackReport {
        lengths,
        spans,
        t_det,
        t_emb,
        t_trk,
        n_dets,
        t_read,
        t_write,
    } = report;
    bar.finish();
    mot.flush()?;
    if frame == 0 {
        bail!("no frames read from {}", args.images.display());
    }
    let mut ls: Vec<usize> = lengths.values().copied().collect();
    ls.sort_unstable();
    let mut span_list: Vec<usize> = spans.values().map(|(a, b)| b - a + 1).collect();
    span_list.sort_unstable();
    let (length_mean, length_median, length_max) = mean_median_max(&ls);
    let (span_mean, span_median, span_max) = mean_median_max(&span_list);
    let n = frame as f64;
    let summary = TrackSummary {
        frames: frame,
        backend,
        fps: n / start.elapsed().as_secs_f64(),
        detect_ms_mean: 1e3 * t_det / n,
        embed_ms_mean: 1e3 * t_emb / n,
        track_ms_mean: 1e3 * t_trk / n,
        detections_per_frame: n_dets as f64 / n,
        tracks: ls.len(),
        track_length_mean: length_mean,
        track_length_median: length_median,
        track_length_max: length_max,
        tracks_over_50_frames: ls.iter().filter(|&&l| l > 50).count(),
        track_span_mean: span_mean,
        track_span_median: span_median,
        track_span_max: span_max,
        read_ms_mean: 1e3 * t_read / n,
        write_ms_mean: 1e3 * t_write / n,
        track_lengths: ls,
    };
    std::fs::write(
        args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}

pub fn run_models_fetch(args: &ModelsFetchArgs) -> anyhow::Result<()> {
    let cache = args
        .cache
        .clone()
        .map(|root| ModelCache { root })
        .unwrap_or_else(ModelCache::from_env);
    crate::checks::prepare_out_dir("--cache", &cache.root)?;
    let scripts = cache.root.join("scripts");
    std::fs::create_dir_all(&scripts)
        .with_context(|| format!("--cache: creating {}", scripts.display()))?;
    for (name, text) in [
        ("fetch_models.py", models::FETCH_SCRIPT),
        ("convert_embedder.py", models::CONVERT_SCRIPT),
        ("manifest.json", models::MANIFEST_JSON),
        ("fetch_test_assets.sh", models::TEST_ASSETS_SCRIPT),
        ("reference_outputs.py", models::REFERENCE_SCRIPT),
        ("detector_variants.py", models::VARIANTS_SCRIPT),
    ] {
        let p = scripts.join(name);
        std::fs::write(&p, text).with_context(|| format!("--cache: writing {}", p.display()))?;
    }
    let mut cmd = std::process::Command::new(&args.python);
    cmd.arg(scripts.join("fetch_models.py"))
        .arg("--cache")
        .arg(&cache.root);
    if args.force {
        cmd.arg("--force");
    }
    let status = cmd
        .status()
        .with_context(|| format!("running {}", args.python))?;
    if !status.success() {
        bail!("model fetch failed ({status})");
    }
    let checks = models::verify(&cache)?;
    for c in &checks {
        println!(
            "{} {}",
            if c.ok() { "ok      " } else { "MISMATCH" },
            c.file
        );
    }
    if checks.iter().any(|c| !c.ok()) {
        bail!("checksums differ from scripts/models/manifest.json");
    }
    if args.test_assets {
        let status = std::process::Command::new("bash")
            .arg(scripts.join("fetch_test_assets.sh"))
            .env("TAGALONG_CACHE", &cache.root)
            .status()
            .context("running bash")?;
        if !status.success() {
            bail!("test asset fetch failed ({status})");
        }
    }
    println!("models in {}", cache.models().display());
    Ok(())
}
