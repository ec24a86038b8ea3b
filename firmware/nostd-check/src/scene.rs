//! The synthetic world the catcher runs against, allocation-free: a throw on the
//! firmware's own flight model (nominal drag), an arm that is exactly where it was last
//! commanded, and a camera that returns the window the detector asked for, grey with the
//! ball painted in as a disk. Simple on purpose; host-sim has the physical world.

use firmware::camera::Intrinsics;
use firmware::config::EstimatorConfig;
use firmware::estimate::{BallEstimate, BallModel, Params};
use firmware::vision::{Frame, MAX_WINDOW_PIXELS, PixelFormat, Window};
use nalgebra::{Isometry3, Point3, Vector3};

/// The largest window the detector asks for, RGB8.
pub const FRAME_BYTES: usize = MAX_WINDOW_PIXELS * 3;

const GREY: [u8; 3] = [128, 128, 128];
/// host-sim's ball orange.
const ORANGE: [u8; 3] = [235, 110, 20];

/// Nearest the ball is drawn to the camera plane, m.
const NEAR_M: f64 = 0.05;

fn theta(p: &Vector3<f64>, v: &Vector3<f64>, kd: f64) -> Params {
    Params::from_iterator(p.iter().chain(v.iter()).copied().chain([kd]))
}

/// One throw and the flight model it follows.
pub struct Throw {
    model: BallModel,
    theta: Params,
    release_ns: u64,
}

impl Throw {
    /// host-sim's paper-like throw, from (0.1, 1.7, 4.5) m to (0, 1, 0.8) m in 1.1 s,
    /// released at `release_ns`.
    pub fn paper(config: &EstimatorConfig, release_ns: u64) -> Option<Self> {
        let model = BallModel::new(config).ok()?;
        let kd = config.ball.drag_factor_per_m();
        let (from, to, flight_s) = (Vector3::new(0.1, 1.7, 4.5), Vector3::new(0.0, 1.0, 0.8), 1.1);
        // The drag-free aim, then corrected by the miss: the arrival moves by about the
        // flight time per unit of release velocity.
        let mut v = (to - from - config.gravity_m_s2 * (0.5 * flight_s * flight_s)) / flight_s;
        for _ in 0..20 {
            let arrival = model.state_at(&theta(&from, &v, kd), flight_s).ok()?.p;
            v += (to - arrival) / flight_s;
        }
        Some(Self { model, theta: theta(&from, &v, kd), release_ns })
    }

    /// The ball's centre at `t_ns`, from the release on, while the model integrates.
    pub fn position(&self, t_ns: u64) -> Option<Vector3<f64>> {
        let t_s = t_ns.checked_sub(self.release_ns)? as f64 * 1e-9;
        self.model.state_at(&self.theta, t_s).ok().map(|x| x.p)
    }

    /// How far `estimate` (time origin `t0_ns`) puts the ball at `t_ns` from where it is, m.
    pub fn error_m(&self, estimate: &BallEstimate, t0_ns: u64, t_ns: u64) -> Option<f64> {
        let t_s = t_ns.checked_sub(t0_ns)? as f64 * 1e-9;
        let estimated = self.model.state_at(&estimate.params, t_s).ok()?.p;
        Some((estimated - self.position(t_ns)?).norm())
    }
}

/// The ball's image: a disk, sensor pixels (pixel centres at integer coordinates).
#[derive(Clone, Copy, Debug)]
pub struct Disk {
    /// Centre, px.
    pub u: f64,
    /// See `u`.
    pub v: f64,
    /// Radius, px.
    pub r: f64,
}

impl Disk {
    /// The image of a ball of `radius_m` at `ball` from a camera at `pose` (camera to
    /// world), if in front of it; distortion-free intrinsics.
    pub fn of(
        camera: &Intrinsics,
        pose: &Isometry3<f64>,
        ball: &Vector3<f64>,
        radius_m: f64,
    ) -> Option<Self> {
        let p = pose.inverse_transform_point(&Point3::from(*ball));
        (p.z > NEAR_M).then(|| Self {
            u: camera.fx_px * p.x / p.z + camera.cx_px,
            v: camera.fy_px * p.y / p.z + camera.cy_px,
            r: camera.fx_px * radius_m / p.z,
        })
    }

    fn contains(&self, x: f64, y: f64) -> bool {
        let (dx, dy) = (x - self.u, y - self.v);
        dx * dx + dy * dy <= self.r * self.r
    }

    /// Whole inside `window` with a pixel to spare, and no smaller than the detector's
    /// smallest blob: a frame the detector should find it in.
    pub fn findable_in(&self, window: &Window, min_area_px: u32) -> bool {
        let (x0, y0) = (f64::from(window.x), f64::from(window.y));
        let (x1, y1) = (x0 + f64::from(window.width) - 1.0, y0 + f64::from(window.height) - 1.0);
        let area = core::f64::consts::PI * self.r * self.r;
        self.u - self.r > x0 + 1.0
            && self.u + self.r < x1 - 1.0
            && self.v - self.r > y0 + 1.0
            && self.v + self.r < y1 - 1.0
            && area >= 2.0 * f64::from(min_area_px)
    }
}

/// Paints `window` into `pixels` (RGB8, rows back to back): grey, and `disk`. The frame,
/// exposed at `t_ns`; `None` if the window does not fit the buffer or the sensor.
pub fn frame<'a>(
    pixels: &'a mut [u8; FRAME_BYTES],
    camera: &Intrinsics,
    window: &Window,
    disk: Option<&Disk>,
    t_ns: u64,
) -> Option<Frame<'a>> {
    let bytes = pixels.get_mut(..window.pixels() * 3)?;
    let width = window.width as usize;
    for (i, px) in bytes.chunks_exact_mut(3).enumerate() {
        let (x, y) = (f64::from(window.x) + (i % width) as f64, f64::from(window.y) + (i / width) as f64);
        px.copy_from_slice(if disk.is_some_and(|d| d.contains(x, y)) { &ORANGE } else { &GREY });
    }
    let sensor = (camera.width_px, camera.height_px);
    Frame::new(
        bytes,
        window.width,
        window.height,
        width * 3,
        PixelFormat::Rgb8,
        (window.x, window.y),
        sensor,
        t_ns,
    )
    .ok()
}
