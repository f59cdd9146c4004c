//! The camera path in its own thread: frames go in, person boxes with their embeddings come
//! out, and whoever submits (the LiDAR tick on a robot, the frame reader offline) never waits
//! on the networks.
//!
//! Two policies for a frame that arrives while the networks are busy:
//! - [`Backpressure::Block`] (offline, every frame counts): `submit` waits for room in a
//!   queue of `capacity` frames, so reading/decoding overlaps inference;
//! - [`Backpressure::DropOldest`] (live camera): `submit` never waits; when the queue is full
//!   the oldest waiting frame is dropped (counted in [`CameraWorker::dropped`]), so the
//!   detections that come out are always of the newest frame the networks could take.
//!
//! Each result carries the frame's capture stamp and sequence number, so a consumer fuses it
//! at its capture time (the runtime does; paper §III-B), however late it comes out.

use std::collections::VecDeque;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

use image::RgbImage;
use tagalong_core::{Detection, Stamp};

use crate::detector::{Detector, PersonDetection};
use crate::embedder::Embedder;
use crate::error::{Result, VisionError};

/// What happens to a frame submitted while the queue is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backpressure {
    /// Wait for room: every frame is processed, in order.
    Block,
    /// Never wait: drop the oldest waiting frame.
    DropOldest,
}

/// One camera frame handed to the worker.
pub struct CameraJob {
    /// Caller's sequence number (frame index), returned with the result.
    pub seq: u64,
    /// Capture stamp, s.
    pub stamp: Stamp,
    pub image: RgbImage,
}

/// The networks' answer for one frame.
pub struct CameraOutput {
    pub seq: u64,
    pub stamp: Stamp,
    /// The frame, handed back (for drawing) so nothing is copied.
    pub image: RgbImage,
    /// Kept person boxes, best score first.
    pub people: Vec<PersonDetection>,
    /// One embedding per box (None where the crop was degenerate), or all None without an
    /// embedder.
    pub embeddings: Vec<Option<Vec<f32>>>,
    /// Wall time of the detector and the embedder on this frame, s (for reports only).
    pub detect_s: f64,
    pub embed_s: f64,
}

impl CameraOutput {
    /// The core's detections (what the runtime's `Input::Detections` takes).
    pub fn detections(&self) -> Vec<Detection> {
        self.people
            .iter()
            .zip(&self.embeddings)
            .map(|(p, e)| p.to_core(e.clone()))
            .collect()
    }
}

struct Queue {
    jobs: VecDeque<CameraJob>,
    closed: bool,
    dropped: u64,
}

struct Shared {
    queue: Mutex<Queue>,
    /// Signalled when a job is queued or the worker is closed.
    work: Condvar,
    /// Signalled when a job is taken (room for a blocked `submit`).
    room: Condvar,
}

/// What the worker runs on each frame: the detector and embedder ([`Networks`]), or a
/// stand-in in tests.
pub trait FrameProcessor: Send + 'static {
    /// Person boxes and one embedding per box for `image`.
    fn process(&mut self, image: &RgbImage) -> Result<Processed>;
}

/// One frame's boxes and embeddings with the time each network took.
pub struct Processed {
    pub people: Vec<PersonDetection>,
    pub embeddings: Vec<Option<Vec<f32>>>,
    pub detect_s: f64,
    pub embed_s: f64,
}

/// The detector, and the embedder when there is one (None: boxes without embeddings).
pub struct Networks {
    pub detector: Detector,
    pub embedder: Option<Embedder>,
}

impl FrameProcessor for Networks {
    fn process(&mut self, image: &RgbImage) -> Result<Processed> {
        let t0 = Instant::now();
        let people = self.detector.detect(image)?;
        let t1 = Instant::now();
        let embeddings = match self.embedder.as_mut() {
            Some(e) => {
                let boxes: Vec<_> = people.iter().map(|p| p.bbox).collect();
                let out = e.embed(image, &boxes)?;
                if out.len() != people.len() {
                    return Err(VisionError::Inference(format!(
                        "embedder returned {} embeddings for {} boxes",
                        out.len(),
                        people.len()
                    )));
                }
                out
            }
            None => vec![None; people.len()],
        };
        Ok(Processed {
            people,
            embeddings,
            detect_s: (t1 - t0).as_secs_f64(),
            embed_s: t1.elapsed().as_secs_f64(),
        })
    }
}

/// The camera networks on their own thread.
pub struct CameraWorker {
    shared: Arc<Shared>,
    results: Receiver<Result<CameraOutput>>,
    capacity: usize,
    policy: Backpressure,
    handle: Option<JoinHandle<()>>,
}

impl CameraWorker {
    /// Starts the thread, which owns `processor` ([`Networks`] on a robot). At most
    /// `capacity` ≥ 1 frames wait.
    pub fn spawn(
        mut processor: impl FrameProcessor,
        capacity: usize,
        policy: Backpressure,
    ) -> Self {
        let capacity = capacity.max(1);
        let shared = Arc::new(Shared {
            queue: Mutex::new(Queue {
                jobs: VecDeque::with_capacity(capacity),
                closed: false,
                dropped: 0,
            }),
            work: Condvar::new(),
            room: Condvar::new(),
        });
        let (tx, results) = mpsc::channel();
        let worker_shared = Arc::clone(&shared);
        let handle = std::thread::Builder::new()
            .name("tagalong-camera".into())
            .spawn(move || run(&worker_shared, &mut processor, &tx))
            .expect("spawning the camera thread");
        Self {
            shared,
            results,
            capacity,
            policy,
            handle: Some(handle),
        }
    }

    /// Hands in a frame. With [`Backpressure::Block`] this waits while `capacity` frames
    /// are queued; with [`Backpressure::DropOldest`] it returns at once.
    pub fn submit(&self, job: CameraJob) {
        let mut q = lock(&self.shared.queue);
        match self.policy {
            Backpressure::Block => {
                while q.jobs.len() >= self.capacity && !q.closed {
                    q = self.shared.room.wait(q).unwrap_or_else(|e| e.into_inner());
                }
            }
            Backpressure::DropOldest => {
                while q.jobs.len() >= self.capacity {
                    q.jobs.pop_front();
                    q.dropped += 1;
                }
            }
        }
        q.jobs.push_back(job);
        drop(q);
        self.shared.work.notify_one();
    }

    /// A finished frame, if one is ready (never waits).
    pub fn try_next(&self) -> Option<Result<CameraOutput>> {
        self.results.try_recv().ok()
    }

    /// Waits for the next finished frame; `None` once the thread has ended and every result
    /// was taken.
    pub fn next(&self) -> Option<Result<CameraOutput>> {
        self.results.recv().ok()
    }

    /// Frames dropped so far by [`Backpressure::DropOldest`].
    pub fn dropped(&self) -> u64 {
        lock(&self.shared.queue).dropped
    }

    /// No more frames: the thread finishes the queued ones, then ends. Results stay readable.
    pub fn close(&self) {
        lock(&self.shared.queue).closed = true;
        self.shared.work.notify_all();
        self.shared.room.notify_all();
    }
}

impl Drop for CameraWorker {
    fn drop(&mut self) {
        self.close();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

fn lock(m: &Mutex<Queue>) -> std::sync::MutexGuard<'_, Queue> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

fn run(
    shared: &Shared,
    processor: &mut impl FrameProcessor,
    results: &Sender<Result<CameraOutput>>,
) {
    loop {
        let job = {
            let mut q = lock(&shared.queue);
            loop {
                if let Some(job) = q.jobs.pop_front() {
                    break job;
                }
                if q.closed {
                    return;
                }
                q = shared.work.wait(q).unwrap_or_else(|e| e.into_inner());
            }
        };
        shared.room.notify_one();
        let out = processor.process(&job.image).map(|p| CameraOutput {
            seq: job.seq,
            stamp: job.stamp,
            image: job.image,
            people: p.people,
            embeddings: p.embeddings,
            detect_s: p.detect_s,
            embed_s: p.embed_s,
        });
        if results.send(out).is_err() {
            return; // nobody listens any more
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc::SyncSender;

    /// Answers each frame with one box whose score is the frame's first red value, after
    /// the test lets it go (so the test controls when the "networks" are busy).
    struct Gated {
        go: Receiver<()>,
        started: SyncSender<u8>,
    }

    impl FrameProcessor for Gated {
        fn process(&mut self, image: &RgbImage) -> Result<Processed> {
            let tag = image.get_pixel(0, 0)[0];
            let _ = self.started.send(tag);
            self.go
                .recv()
                .map_err(|_| VisionError::Inference("test ended".into()))?;
            if tag == 255 {
                return Err(VisionError::Inference("frame 255 fails".into()));
            }
            Ok(Processed {
                people: vec![PersonDetection {
                    bbox: tagalong_core::PixelBox::new(0.0, 0.0, 1.0, 1.0),
                    score: f32::from(tag),
                    class_id: 0,
                    class_name: "person".into(),
                    label: "person".into(),
                }],
                embeddings: vec![None],
                detect_s: 0.0,
                embed_s: 0.0,
            })
        }
    }

    fn job(seq: u64) -> CameraJob {
        CameraJob {
            seq,
            stamp: Stamp(seq as f64 * 0.1),
            image: RgbImage::from_pixel(2, 2, image::Rgb([seq as u8, 0, 0])),
        }
    }

    fn gated(capacity: usize, policy: Backpressure) -> (CameraWorker, Sender<()>, Receiver<u8>) {
        let (go_tx, go) = mpsc::channel();
        let (started, started_rx) = mpsc::sync_channel(64);
        let w = CameraWorker::spawn(Gated { go, started }, capacity, policy);
        (w, go_tx, started_rx)
    }

    #[test]
    fn a_live_camera_never_waits_and_keeps_the_newest_frames() {
        let (w, go, started) = gated(1, Backpressure::DropOldest);
        w.submit(job(1));
        assert_eq!(started.recv().unwrap(), 1, "frame 1 is being processed");
        // The networks are busy: frames 2..=5 arrive; only the newest waits.
        for k in 2..=5 {
            w.submit(job(k));
        }
        assert_eq!(w.dropped(), 3);
        assert!(w.try_next().is_none(), "nothing finished yet");
        go.send(()).unwrap();
        let first = w.next().unwrap().unwrap();
        assert_eq!((first.seq, first.stamp), (1, Stamp(0.1)));
        assert_eq!(
            started.recv().unwrap(),
            5,
            "then the newest frame, not frame 2"
        );
        go.send(()).unwrap();
        let second = w.next().unwrap().unwrap();
        assert_eq!(second.seq, 5);
        assert_eq!(second.detections().len(), 1);
        assert_eq!(second.detections()[0].score, 5.0);
    }

    #[test]
    fn offline_every_frame_comes_out_in_order_and_errors_are_results() {
        let (w, go, _started) = gated(2, Backpressure::Block);
        for _ in 0..4 {
            go.send(()).unwrap();
        }
        for k in [1, 2, 255, 3] {
            w.submit(job(k));
        }
        w.close();
        let seqs: Vec<_> = std::iter::from_fn(|| w.next())
            .map(|r| r.map(|o| o.seq).map_err(|e| e.to_string()))
            .collect();
        assert_eq!(
            seqs,
            vec![
                Ok(1),
                Ok(2),
                Err("inference failed: frame 255 fails".into()),
                Ok(3)
            ]
        );
        assert_eq!(w.dropped(), 0);
    }

    #[test]
    fn dropping_the_worker_ends_its_thread() {
        let (w, go, started) = gated(1, Backpressure::Block);
        w.submit(job(1));
        assert_eq!(started.recv().unwrap(), 1);
        drop(go); // the stand-in fails its frame once the test lets go
        drop(w); // joins: would hang if the thread did not end
    }
}
