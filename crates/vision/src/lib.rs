//! Line vision for the hexapod (seed ch. 12, 15, App. D).
//!
//! - [`canny`]: the seed's Canny edge detector (channel, optional 2× downsampling, 5×5 integer
//!   Gaussian, Sobel, |Gx| + |Gy|, direction by lookup, non-maximum suppression with the double
//!   threshold, hysteresis).
//! - [`reference`](mod@reference): the seed's five steps from the edge map to the line's goal points.
//! - [`Detector`]: both, with reusable buffers (no allocation per frame once warm), every
//!   stage's output inspectable.
//! - [`calib`]: DLT and floor-homography calibration, back-projection onto the floor, also under
//!   the body's roll and pitch.
//! - [`io`]: image files (PNG, JPEG, PPM) and overlays.
//!
//! Frames of any size from any source: the detector does not know where frames come from.

pub mod calib;
pub mod canny;
pub mod io;
pub mod reference;

use hexapod_kinematics::io::ImageFrame;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

pub use calib::{CalibError, FloorMap, Homography, ProjectionMatrix};
pub use canny::{Channel, Thresholds};
pub use reference::{Reference, ReferenceParams};

/// Errors of the vision crate that are not calibration errors.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    #[error("frame of {width}×{height} px needs {expected} RGB bytes, found {found}")]
    FrameSize {
        width: usize,
        height: usize,
        expected: usize,
        found: usize,
    },
    #[error("invalid detector setting: {0}")]
    Config(String),
    #[error("{path}: {message}")]
    Image { path: String, message: String },
}

/// Detector settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    pub channel: Channel,
    /// Average 2 × 2 blocks first (the seed: 176 × 143 → 88 × 72).
    pub downsample: bool,
    pub thresholds: Thresholds,
    pub reference: ReferenceParams,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            channel: Channel::Red,
            downsample: true,
            thresholds: Thresholds::default(),
            reference: ReferenceParams::default(),
        }
    }
}

impl DetectorConfig {
    pub fn validate(&self) -> Result<(), VisionError> {
        self.thresholds.validate().map_err(VisionError::Config)?;
        self.reference.validate().map_err(VisionError::Config)
    }
}

/// What the detector found in one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Detection {
    /// Capture time of the frame, s.
    pub time_s: f64,
    /// Processed (after downsampling) frame size, px.
    pub width: usize,
    pub height: usize,
    /// Input pixels per processed pixel (2 when downsampled).
    pub scale: f64,
    /// The frame's largest gradient and the thresholds used.
    pub max_gradient: u16,
    pub low: u16,
    pub high: u16,
    /// Goal points in processed-frame pixels (x right, y down; pixel centres at integers).
    pub goals: Vec<Vector2<f64>>,
    /// The same goal points in input-frame pixels.
    pub goals_input: Vec<Vector2<f64>>,
    /// Where the line ends inside the frame (a dead end in view), processed-frame px, and the
    /// same in input-frame px.
    pub line_ends: Vec<Vector2<f64>>,
    pub line_ends_input: Vec<Vector2<f64>>,
    /// The floor's colour just ahead (the frame's bottom third, the tape left out): mean RGB,
    /// 0–255; `None` where too little of it is floor. See [`floor_colour`].
    pub floor_rgb: Option<[f64; 3]>,
}

impl Detection {
    /// No line in sight.
    pub fn no_line(&self) -> bool {
        self.goals.is_empty()
    }

    /// More than two places where the line leaves the image: a junction of the course.
    pub fn crossroad(&self) -> bool {
        self.goals.len() > 2
    }
}

/// The floor's colour in the bottom third of a packed RGB frame (the floor nearest the body):
/// the mean of every other pixel of every other row there whose luminance is at least 60 % of
/// the band's 95th percentile (which leaves the black tape and its shadow out), or `None`
/// when fewer than a quarter of them are. A 256-bin histogram on the stack: no allocation.
pub fn floor_colour(rgb: &[u8], width: usize, height: usize) -> Option<[f64; 3]> {
    if width == 0 || height < 3 || rgb.len() < 3 * width * height {
        return None;
    }
    let luma = |p: &[u8]| (77 * p[0] as u32 + 150 * p[1] as u32 + 29 * p[2] as u32) >> 8;
    let rows = (2 * height / 3..height).step_by(2);
    let mut hist = [0u32; 256];
    let mut n = 0u32;
    for y in rows.clone() {
        for x in (0..width).step_by(2) {
            let i = 3 * (y * width + x);
            hist[luma(&rgb[i..i + 3]).min(255) as usize] += 1;
            n += 1;
        }
    }
    let (mut seen, mut p95) = (0u32, 255u32);
    for (l, &c) in hist.iter().enumerate() {
        seen += c;
        if seen * 20 >= n * 19 {
            p95 = l as u32;
            break;
        }
    }
    // A band whose brightest twentieth is this dark is tape (or no light), not floor.
    if p95 < MIN_FLOOR_LUMA {
        return None;
    }
    let floor = p95 * 3 / 5;
    let (mut sum, mut k) = ([0u64; 3], 0u32);
    for y in rows {
        for x in (0..width).step_by(2) {
            let i = 3 * (y * width + x);
            let px = &rgb[i..i + 3];
            if luma(px) >= floor {
                for c in 0..3 {
                    sum[c] += px[c] as u64;
                }
                k += 1;
            }
        }
    }
    (k * 4 >= n && k > 0).then(|| sum.map(|v| v as f64 / k as f64))
}

/// The darkest floor's luminance the camera can see (the brown carpet under the dimmest light
/// the simulation draws, 0.7 of its 112), 0–255: the tape is 28.
pub const MIN_FLOOR_LUMA: u32 = 60;

/// The line detector with its buffers. Each stage's output stays readable after a run.
#[derive(Debug, Clone, Default)]
pub struct Detector {
    pub config: DetectorConfig,
    intensity: Vec<u8>,
    smooth: Vec<u8>,
    gx: Vec<i16>,
    gy: Vec<i16>,
    magnitude: Vec<u16>,
    direction: Vec<u8>,
    classes: Vec<u8>,
    edges: Vec<u8>,
    row: Vec<u16>,
    sobel_rows: Vec<i16>,
    stack: Vec<u32>,
    reference: Reference,
    detection: Detection,
}

impl Detector {
    pub fn new(config: DetectorConfig) -> Result<Self, VisionError> {
        config.validate()?;
        Ok(Self {
            config,
            ..Self::default()
        })
    }

    /// Detect the line in a frame.
    pub fn detect_frame(&mut self, frame: &ImageFrame) -> Result<&Detection, VisionError> {
        self.detect(
            &frame.rgb,
            frame.width as usize,
            frame.height as usize,
            frame.time_s,
        )
    }

    /// Detect the line in packed 8-bit RGB (`3 × width × height` bytes, rows top to bottom).
    pub fn detect(
        &mut self,
        rgb: &[u8],
        width: usize,
        height: usize,
        time_s: f64,
    ) -> Result<&Detection, VisionError> {
        let expected = 3 * width * height;
        if rgb.len() != expected {
            return Err(VisionError::FrameSize {
                width,
                height,
                expected,
                found: rgb.len(),
            });
        }
        let c = self.config;
        let (w, h) = canny::extract(
            rgb,
            width,
            height,
            c.channel,
            c.downsample,
            &mut self.intensity,
        );
        canny::gaussian(&self.intensity, w, h, &mut self.smooth, &mut self.row);
        let max = canny::sobel(
            &self.smooth,
            w,
            h,
            &mut self.gx,
            &mut self.gy,
            &mut self.magnitude,
            &mut self.sobel_rows,
        );
        let (low, high) = c.thresholds.levels(max);
        canny::suppress(
            &self.magnitude,
            &self.gx,
            &self.gy,
            w,
            h,
            low,
            high,
            &mut self.classes,
            &mut self.direction,
        );
        canny::hysteresis(&self.classes, w, h, &mut self.edges, &mut self.stack);
        self.reference.run(
            &self.edges,
            &self.direction,
            &self.smooth,
            w,
            h,
            &c.reference,
        );
        let scale = if c.downsample { 2.0 } else { 1.0 };
        let d = &mut self.detection;
        d.time_s = time_s;
        d.width = w;
        d.height = h;
        d.scale = scale;
        d.max_gradient = max;
        d.low = low;
        d.high = high;
        d.goals.clear();
        d.goals.extend_from_slice(&self.reference.goals);
        d.goals_input.clear();
        // A processed pixel's centre is the centre of the 2 × 2 block it averages.
        let offset = (scale - 1.0) / 2.0;
        d.goals_input.extend(
            self.reference
                .goals
                .iter()
                .map(|g| g * scale + Vector2::repeat(offset)),
        );
        d.line_ends.clear();
        d.line_ends.extend_from_slice(&self.reference.line_ends);
        d.line_ends_input.clear();
        d.line_ends_input.extend(
            self.reference
                .line_ends
                .iter()
                .map(|g| g * scale + Vector2::repeat(offset)),
        );
        d.floor_rgb = floor_colour(rgb, width, height);
        Ok(&self.detection)
    }

    /// Bytes held by the detector's buffers (for checking that a warm detector does not grow).
    pub fn capacity_bytes(&self) -> usize {
        fn cap<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        cap(&self.intensity)
            + cap(&self.smooth)
            + cap(&self.gx)
            + cap(&self.gy)
            + cap(&self.sobel_rows)
            + cap(&self.magnitude)
            + cap(&self.direction)
            + cap(&self.classes)
            + cap(&self.edges)
            + cap(&self.row)
            + cap(&self.stack)
            + cap(&self.detection.goals)
            + cap(&self.detection.goals_input)
            + self.reference.capacity_bytes()
    }

    /// The last detection.
    pub fn detection(&self) -> &Detection {
        &self.detection
    }
    /// Processed size of the last frame.
    pub fn size(&self) -> (usize, usize) {
        (self.detection.width, self.detection.height)
    }
    /// The channel (after downsampling) of the last frame.
    pub fn intensity(&self) -> &[u8] {
        &self.intensity
    }
    /// The Gaussian-smoothed intensity.
    pub fn smoothed(&self) -> &[u8] {
        &self.smooth
    }
    /// |Gx| + |Gy|.
    pub fn magnitude(&self) -> &[u16] {
        &self.magnitude
    }
    /// Sobel Gx and Gy.
    pub fn gradients(&self) -> (&[i16], &[i16]) {
        (&self.gx, &self.gy)
    }
    /// Quantized gradient directions (see [`canny::direction`]), looked up where the magnitude
    /// reaches the low threshold (0 elsewhere).
    pub fn directions(&self) -> &[u8] {
        &self.direction
    }
    /// Non-maximum suppression and double threshold: 0 none, 1 weak, 2 strong.
    pub fn classes(&self) -> &[u8] {
        &self.classes
    }
    /// The edge map after hysteresis (0/1).
    pub fn edges(&self) -> &[u8] {
        &self.edges
    }
    /// Clusters, segments, junctions, chains and goals.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }
}
