//! Device timestamps on the controller's clock.
//!
//! The camera stamps each frame on its own clock; the host sees the frame complete a
//! little later (readout, transfer, the stream thread). The offset between the two clocks
//! is estimated as the smallest (arrival − stamp) seen: the frame that came through the
//! fastest. That absorbs the camera's shortest stamp-to-arrival delay, which
//! [`StampModel::min_latency_ns`] gives back (from the datasheet or a measurement; left at
//! 0, stamps are late by it).
//!
//! Drift: the two clocks run at slightly different rates (crystals, tens of ppm). A clock
//! falling behind makes (arrival − stamp) shrink, and the minimum follows at once; one
//! running ahead makes it grow, and the estimate may rise by at most
//! [`StampModel::drift_ppm`] of the time elapsed. A camera synchronised to the host by PTP
//! needs neither, but is served the same way.

/// Which instant of an exposure the camera's timestamp marks (vendor specific).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StampAt {
    /// The start of the exposure (most GigE Vision cameras, and Aravis's fake camera).
    ExposureStart,
    /// The end of the exposure.
    ExposureEnd,
}

/// How a camera's timestamps relate to its exposures and to the host.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StampModel {
    /// What the stamp marks.
    pub at: StampAt,
    /// The shortest time from the end of an exposure to the whole frame on the host
    /// (readout and transfer of the RoI), ns.
    pub min_latency_ns: u64,
    /// The largest rate difference between the camera's clock and the controller's, ppm.
    pub drift_ppm: u32,
}

impl Default for StampModel {
    fn default() -> Self {
        Self { at: StampAt::ExposureStart, min_latency_ns: 0, drift_ppm: 100 }
    }
}

/// The running estimate of the camera-to-controller clock offset.
#[derive(Clone, Debug)]
pub struct StampMapper {
    model: StampModel,
    /// Controller minus camera clock plus the shortest delay, ns, and the arrival it was
    /// last updated at.
    offset: Option<(i128, u64)>,
    last_ns: Option<u64>,
}

impl StampMapper {
    /// No estimate yet.
    pub fn new(model: StampModel) -> Self {
        Self { model, offset: None, last_ns: None }
    }

    /// The mid-exposure time, controller clock, of a frame stamped `stamp_ns` (camera
    /// clock; 0: the camera gives none, the arrival stands in) that completed on the host
    /// at `arrival_ns` (controller clock), exposed for `exposure_ns`. Strictly increasing
    /// from frame to frame, and never after the arrival less the shortest delay.
    pub fn mid_exposure(&mut self, stamp_ns: u64, arrival_ns: u64, exposure_ns: u64) -> u64 {
        let end = match (stamp_ns, self.model.at) {
            (0, _) => arrival_ns,
            (s, StampAt::ExposureStart) => s.saturating_add(exposure_ns),
            (s, StampAt::ExposureEnd) => s,
        };
        let sample = i128::from(arrival_ns) - i128::from(end);
        let offset = match self.offset {
            None => sample,
            Some((o, since)) => {
                let elapsed = i128::from(arrival_ns.saturating_sub(since));
                (o + elapsed * i128::from(self.model.drift_ppm) / 1_000_000).min(sample)
            }
        };
        self.offset = Some((offset, arrival_ns));
        let end_ctrl = i128::from(end) + offset - i128::from(self.model.min_latency_ns);
        let mid = end_ctrl - i128::from(exposure_ns / 2);
        let mid = u64::try_from(mid.max(0)).unwrap_or(u64::MAX);
        // A faster frame lowers the offset: never let that step a stamp back in time.
        let mid = match self.last_ns {
            Some(last) if mid <= last => last + 1,
            _ => mid,
        };
        self.last_ns = Some(mid);
        mid
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fastest_frame_sets_the_offset_and_stamps_keep_their_spacing() {
        let model = StampModel { at: StampAt::ExposureStart, min_latency_ns: 100_000, drift_ppm: 0 };
        let mut m = StampMapper::new(model);
        // Camera clock 1 s ahead of the controller's; 1 ms exposures every 5 ms; arrival
        // 1.1 ms + jitter after the end of the exposure.
        let (cam0, exposure) = (1_000_000_000u64, 1_000_000u64);
        let jitter = [400_000u64, 0, 250_000, 30_000, 0];
        let mids: std::vec::Vec<u64> = (0..5u64)
            .map(|k| {
                let start_ctrl = 10_000_000 + 5_000_000 * k;
                let arrival = start_ctrl + exposure + 100_000 + jitter[k as usize];
                m.mid_exposure(cam0 + start_ctrl, arrival, exposure)
            })
            .collect();
        // From the second frame (jitter 0) on, exact: start + exposure/2.
        for (k, &mid) in mids.iter().enumerate().skip(1) {
            assert_eq!(mid, 10_000_000 + 5_000_000 * k as u64 + 500_000, "frame {k}");
        }
        // The first, before the estimate saw a fast frame: late by its jitter.
        assert_eq!(mids[0], 10_500_000 + 400_000);
    }

    #[test]
    fn a_drifting_clock_is_followed_and_no_stamp_goes_back() {
        let model = StampModel { at: StampAt::ExposureEnd, min_latency_ns: 0, drift_ppm: 100 };
        let mut m = StampMapper::new(model);
        // The camera's clock runs 50 ppm slow: (arrival − stamp) grows 50 ns per ms.
        let mut last = 0;
        for k in 0..2000u64 {
            let arrival = 1_000_000 * k + 2_000_000;
            let stamp = 1_000_000 * k - 50 * k + 5_000_000_000;
            let mid = m.mid_exposure(stamp, arrival, 0);
            assert!(mid > last || k == 0, "frame {k}: {mid} after {last}");
            assert!(mid <= arrival, "frame {k}: mid-exposure {mid} after its arrival {arrival}");
            // Within the drift allowance of the truth (arrival, at zero latency).
            assert!(arrival - mid <= 100, "frame {k}: {} ns behind", arrival - mid);
            last = mid;
        }
        // No camera stamp: the arrival less the shortest delay.
        let mut m = StampMapper::new(StampModel { min_latency_ns: 1_000, ..model });
        assert_eq!(m.mid_exposure(0, 50_000, 10_000), 50_000 - 1_000 - 5_000);
    }
}
