//! What the sensor reads out and when (docs/design.md §5, §6): the exposure clock, the
//! window registers latched at each exposure start, the link and the frame queue.
//!
//! **Timing.** Exposure k starts at t_k = k P (P the frame period, t = 0 the camera's
//! first exposure), lasts E (global shutter) and is stamped at its middle,
//! t_mid = k P + ⌊E/2⌋. Its bytes reach the controller at
//!
//! ```text
//! t_available = max(k P + E + D + J_k, t_available of frame k − 1),   J_k uniform in [−J, J] ns
//! ```
//!
//! (D the transfer + processing delay, J its jitter, drawn per frame): one link carries
//! the frames, so they arrive in order. Delivered frames wait in a bounded queue; a frame
//! arriving at a full queue pushes out the oldest, which is counted as dropped.
//!
//! **Region of interest.** The sensor reads either the whole image or a fixed-size window.
//! A request made at t_r applies from the first exposure that *starts* after t_r (a sensor
//! latches its window registers at the start of an exposure), so the exposure under way
//! keeps its window. Offsets are clamped into the image and, for Bayer, rounded down to
//! even values (for YUYV the x offset), so the crop keeps the sensor's mosaic phase.

use firmware::vision::frame::PixelFormat;

use super::capture::{Exposure, SimFrame};
use super::config::CameraWorldConfig;
use super::{SensorError, SimCamera};
use firmware::vision::Window;

/// What the sensor reads out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Readout {
    /// The whole image.
    Full,
    /// A window of the configured size at these (clamped, aligned) offsets.
    Roi {
        /// Left column, px.
        x: u32,
        /// Top row, px.
        y: u32,
    },
}

impl CameraWorldConfig {
    /// The largest offset (x, y) a region of interest may have, after clamping and the
    /// format's alignment.
    fn max_roi_offset(&self) -> (u32, u32) {
        let (ax, ay) = self.alignment();
        let x = self.intrinsics.width_px - self.roi_width_px;
        let y = self.intrinsics.height_px - self.roi_height_px;
        (x - x % ax, y - y % ay)
    }

    /// Offsets are multiples of these: Bayer keeps its 2 × 2 phase, YUYV its pixel pairs.
    fn alignment(&self) -> (u32, u32) {
        match self.pixel_format {
            PixelFormat::Bayer8(_) => (2, 2),
            PixelFormat::Yuyv => (2, 1),
            PixelFormat::Rgb8 | PixelFormat::Bgr8 => (1, 1),
        }
    }

    /// The sensor pixels `readout` reads.
    fn window(&self, readout: Readout) -> Window {
        let i = &self.intrinsics;
        match readout {
            Readout::Full => Window { x: 0, y: 0, width: i.width_px, height: i.height_px },
            Readout::Roi { x, y } => Window { x, y, width: self.roi_width_px, height: self.roi_height_px },
        }
    }
}

impl SimCamera {
    /// The time the camera was advanced to, ns.
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// The window the last exposure latched.
    pub fn readout(&self) -> Readout {
        self.readout
    }

    /// Frames pushed out of a full queue so far.
    pub fn dropped_frames(&self) -> u64 {
        self.dropped
    }

    /// Exposures captured so far.
    pub fn frames_captured(&self) -> u64 {
        self.next_index
    }

    /// Frames arrived and waiting for `poll`.
    pub fn queued(&self) -> usize {
        self.ready.len()
    }

    /// Start of exposure k, ns: k P.
    pub fn exposure_start_ns(&self, k: u64) -> Option<u64> {
        k.checked_mul(self.config.frame_period_ns)
    }

    /// Asks for a window at (`offset_x`, `offset_y`) from the first exposure starting after
    /// `now_ns`; returns the offsets that will be read out (clamped into the image, aligned
    /// for the format).
    pub fn request_roi(
        &mut self,
        now_ns: u64,
        offset_x: i64,
        offset_y: i64,
    ) -> Result<(u32, u32), SensorError> {
        let (max_x, max_y) = self.config.max_roi_offset();
        let (ax, ay) = self.config.alignment();
        let clamp = |v: i64, max: u32, a: u32| {
            let v = v.clamp(0, max as i64) as u32;
            v - v % a
        };
        let (x, y) = (clamp(offset_x, max_x, ax), clamp(offset_y, max_y, ay));
        self.request(now_ns, Readout::Roi { x, y })?;
        Ok((x, y))
    }

    /// Asks for the whole image from the first exposure starting after `now_ns`.
    pub fn request_full_frame(&mut self, now_ns: u64) -> Result<(), SensorError> {
        self.request(now_ns, Readout::Full)
    }

    fn request(&mut self, now_ns: u64, readout: Readout) -> Result<(), SensorError> {
        let latest = self.now_ns.max(self.last_request_ns);
        if now_ns < latest {
            return Err(SensorError::TimeWentBackwards { now_ns, camera_ns: latest });
        }
        self.last_request_ns = now_ns;
        // Only the last request before each exposure start matters: one that no exposure
        // start separates from its predecessor replaces it.
        let period = self.config.frame_period_ns;
        let next_start_after = |t: u64| (t / period).saturating_add(1);
        if let Some(last) = self.pending.back_mut()
            && next_start_after(last.0) == next_start_after(now_ns)
        {
            *last = (now_ns, readout);
            return Ok(());
        }
        self.pending.push_back((now_ns, readout));
        Ok(())
    }

    /// The window exposure k latches at its start `start_ns`: the last request before it.
    fn latch(&mut self, start_ns: u64) -> Readout {
        while let Some(&(t, r)) = self.pending.front() {
            if t >= start_ns {
                break;
            }
            self.readout = r;
            self.pending.pop_front();
        }
        self.readout
    }

    /// Runs the camera to `now_ns`: every exposure that has ended by then is captured, its
    /// world taken from `scene_at(t_mid_exposure_ns)`, and every frame that has arrived by
    /// then joins the queue.
    pub fn advance_to(
        &mut self,
        now_ns: u64,
        mut scene_at: impl FnMut(u64) -> Exposure,
    ) -> Result<(), SensorError> {
        if now_ns < self.now_ns {
            return Err(SensorError::TimeWentBackwards { now_ns, camera_ns: self.now_ns });
        }
        loop {
            let k = self.next_index;
            let start = self.exposure_start_ns(k).ok_or(SensorError::TimeOverflow)?;
            let end = start.checked_add(self.config.exposure_ns).ok_or(SensorError::TimeOverflow)?;
            if end > now_ns {
                break;
            }
            let mid = start + self.config.exposure_ns / 2;
            let readout = self.latch(start);
            let exposure = scene_at(mid);
            let frame = self.capture(k, mid, end, self.config.window(readout), &exposure)?;
            self.next_index += 1;
            self.in_flight.push_back(frame);
        }
        self.now_ns = now_ns;
        while self.in_flight.front().is_some_and(|f| f.t_available_ns <= now_ns) {
            let Some(frame) = self.in_flight.pop_front() else { break };
            if self.ready.len() >= self.config.queue_capacity as usize {
                self.ready.pop_front();
                self.dropped += 1;
            }
            self.ready.push_back(frame);
        }
        Ok(())
    }

    /// The oldest frame that has arrived and not been taken; `now_ns` must be the time
    /// the camera was advanced to (so that no frame arriving by then is missing).
    pub fn poll(&mut self, now_ns: u64) -> Result<Option<SimFrame>, SensorError> {
        if now_ns != self.now_ns {
            return Err(SensorError::PollTime { now_ns, camera_ns: self.now_ns });
        }
        Ok(self.ready.pop_front())
    }
}
