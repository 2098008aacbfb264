//! Line vision for the hexapod (seed ch. 12, 15, App. D).
//!
//! This crate will own the Canny edge detector (5×5 Gaussian, Sobel, non-maximum suppression,
//! double threshold, hysteresis), the seed's five-step reference generation from edges to the
//! line's goal points (clusters, segments, junctions, chains, goals, crossroads, "no line"),
//! camera calibration (DLT and floor homography) and the image-to-floor back-projection.
//! It works on frames of any size from any source and does not know where frames come from.
