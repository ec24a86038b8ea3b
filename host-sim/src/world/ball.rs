//! The ball's true flight, written apart from the firmware's model (docs/design.md §6):
//!
//! ```text
//! ṗ = v,   v̇ = g − k ‖u‖ u + a_M(ω(t), u),   u = v − w,   k = c_w π r² ρ / (2 m)
//! ```
//! with w a constant wind and a_M the Magnus lift of a spinning ball ([`magnus_acceleration`]);
//! drag and lift act on the air-relative velocity u. Integrated by classical RK4 in equal
//! steps of at most [`MAX_STEP_S`] that land exactly on every requested time. The world
//! draws c_w, spin and wind per throw; the estimator assumes drag only, c_w = 0.45.
//!
//! Without spin and wind the arithmetic is exactly that of the drag-only model (u = v − 0
//! is v bit for bit, and the lift is not even added), so such flights keep their bits.

use nalgebra::Vector3;

/// Longest integration step, s: far finer than the estimator's, so the truth is exact to
/// well below the measurement noise.
pub const MAX_STEP_S: f64 = 1e-4;

/// The paper's ball (Sec. V).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ball {
    /// Radius r, m.
    pub radius_m: f64,
    /// Mass m, kg.
    pub mass_kg: f64,
    /// Drag coefficient c_w of this throw.
    pub drag_coefficient: f64,
    /// Air density ρ, kg/m³.
    pub air_density_kg_m3: f64,
}

impl Ball {
    /// The paper's ball with drag coefficient `drag_coefficient`.
    pub fn paper(drag_coefficient: f64) -> Self {
        Self { radius_m: 0.035, mass_kg: 0.026, drag_coefficient, air_density_kg_m3: 1.293 }
    }

    /// k = c_w π r² ρ / (2 m), 1/m.
    pub fn drag_factor_per_m(&self) -> f64 {
        // This order of operations, not c_w · lift_factor_per_m(): the drag-only flights keep their bits.
        let area_m2 = core::f64::consts::PI * self.radius_m * self.radius_m;
        self.drag_coefficient * area_m2 * self.air_density_kg_m3 / (2.0 * self.mass_kg)
    }

    /// ρ π r² / (2 m), 1/m: the factor of C_L ‖u‖² in the lift acceleration (and of c_w ‖u‖²
    /// in the drag's).
    pub fn lift_factor_per_m(&self) -> f64 {
        let area_m2 = core::f64::consts::PI * self.radius_m * self.radius_m;
        area_m2 * self.air_density_kg_m3 / (2.0 * self.mass_kg)
    }

    /// The Magnus acceleration of this ball spinning at `spin_rad_s` with air-relative
    /// velocity `u_m_s`, m/s²; see [`magnus_acceleration`].
    pub fn magnus_acceleration(&self, spin_rad_s: &Vector3<f64>, u_m_s: &Vector3<f64>) -> Vector3<f64> {
        magnus_acceleration(self.lift_factor_per_m() * self.radius_m, self.radius_m, spin_rad_s, u_m_s)
    }
}

/// Lift coefficient of a spinning sphere at spin parameter S = r‖ω‖/‖u‖:
///
/// ```text
/// C_L = 1 / (2 + 1/S) = S / (1 + 2S)
/// ```
///
/// the rounded form of Štěpánek's fit C_L = 1/(2.022 + 0.981/S) to wind-tunnel data of
/// spinning tennis balls (A. Štěpánek, "The aerodynamics of tennis balls — the topspin lob",
/// Am. J. Phys. 56, 138 (1988)): linear (≈ S) at low spin, saturating at ½ for fast spin.
/// A ball of the paper's size at 0–3 rev/s and 4–7 m/s has S ≲ 0.17, C_L ≲ 0.13.
pub fn lift_coefficient(spin_parameter: f64) -> f64 {
    spin_parameter / (1.0 + 2.0 * spin_parameter)
}

/// The Magnus (lift) acceleration, m/s²:
///
/// ```text
/// a_M = (ρ A C_L(S) / (2 m)) ‖u‖² (ω̂ × û) = c · ‖u‖ / (2 r ‖ω‖ + ‖u‖) · (ω × u),   c = ρ A r / (2 m)
/// ```
///
/// perpendicular to spin and air-relative velocity, with C_L from [`lift_coefficient`]. The
/// second form, the one computed, is the first with S = r‖ω‖/‖u‖ put in; it needs no unit
/// vectors, so it is exact and finite down to ω = 0 or u = 0 (where the lift vanishes).
/// `lift_factor` is c (dimensionless), `radius_m` is r.
pub fn magnus_acceleration(
    lift_factor: f64,
    radius_m: f64,
    spin_rad_s: &Vector3<f64>,
    u_m_s: &Vector3<f64>,
) -> Vector3<f64> {
    let w = spin_rad_s;
    let spin = libm::sqrt(w.x * w.x + w.y * w.y + w.z * w.z);
    let speed = libm::sqrt(u_m_s.x * u_m_s.x + u_m_s.y * u_m_s.y + u_m_s.z * u_m_s.z);
    let denominator = 2.0 * radius_m * spin + speed;
    if denominator == 0.0 {
        return Vector3::zeros();
    }
    w.cross(u_m_s) * (lift_factor * speed / denominator)
}

/// Position and velocity of the ball.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallState {
    /// Position, m (world).
    pub p: Vector3<f64>,
    /// Velocity, m/s (world).
    pub v: Vector3<f64>,
}

/// The ball's spin: ω(t) = ω₀ e^(−λ t), t from release.
///
/// Spin-down after Nathan's heuristic (A. M. Nathan, "The effect of spin-down on the flight
/// of a baseball", 2008): the lift acts a lever k_t r off the centre, I ω̇ = −k_t r ½ρA C_L v²,
/// so with C_L ≈ S = rω/v, λ = k_t ρ A r² v / (2 I). For this ball as a thin shell
/// (I = ⅔ m r²) with k_t ≈ 0.1 at v ≈ 6 m/s that is λ ≈ 0.08 1/s: about 10 % of the spin,
/// and ~3 mm of the lift's deflection, lost over a 1.3 s flight. The thrower's default
/// distribution (`world::thrower`) keeps the spin constant
/// (λ = 0); `spin_decay_per_s = 0.08` turns the decay on. λ is held constant over a flight
/// (the speed varies little).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Spin {
    /// ω₀, rad/s (world, right-hand rule).
    pub rad_s: Vector3<f64>,
    /// λ, 1/s.
    pub decay_per_s: f64,
}

impl Spin {
    /// ω at `t_s`, rad/s.
    pub fn at(&self, t_s: f64) -> Vector3<f64> {
        if self.decay_per_s == 0.0 { self.rad_s } else { self.rad_s * libm::exp(-self.decay_per_s * t_s) }
    }

    /// Whether there is no spin at all.
    pub fn is_zero(&self) -> bool {
        self.rad_s == Vector3::zeros()
    }
}

/// One flight, advanced forward in time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Flight {
    gravity_m_s2: Vector3<f64>,
    drag_factor_per_m: f64,
    wind_m_s: Vector3<f64>,
    spin: Spin,
    /// c = ρ A r / (2 m) of [`magnus_acceleration`].
    lift_factor: f64,
    radius_m: f64,
    t_s: f64,
    state: BallState,
}

impl Flight {
    /// A flight in `gravity_m_s2` with drag factor k, in `state` at time 0, in still air
    /// and without spin.
    pub fn new(gravity_m_s2: Vector3<f64>, drag_factor_per_m: f64, state: BallState) -> Self {
        Self {
            gravity_m_s2,
            drag_factor_per_m,
            wind_m_s: Vector3::zeros(),
            spin: Spin::default(),
            lift_factor: 0.0,
            radius_m: 0.0,
            t_s: 0.0,
            state,
        }
    }

    /// This flight in a constant wind `wind_m_s` (m/s, world).
    pub fn with_wind(self, wind_m_s: Vector3<f64>) -> Self {
        Self { wind_m_s, ..self }
    }

    /// This flight with `ball` spinning by `spin` (t counted from this flight's time 0).
    pub fn with_spin(self, ball: &Ball, spin: Spin) -> Self {
        Self { spin, lift_factor: ball.lift_factor_per_m() * ball.radius_m, radius_m: ball.radius_m, ..self }
    }

    /// The current time, s.
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// The state at the current time.
    pub fn state(&self) -> BallState {
        self.state
    }

    /// The wind, m/s.
    pub fn wind_m_s(&self) -> Vector3<f64> {
        self.wind_m_s
    }

    /// The spin.
    pub fn spin(&self) -> Spin {
        self.spin
    }

    /// Advances to `t_s` in equal steps of at most [`MAX_STEP_S`]; an earlier time leaves
    /// the flight where it is (the world only runs forward).
    pub fn advance_to(&mut self, t_s: f64) -> BallState {
        let span_s = t_s - self.t_s;
        if span_s > 0.0 {
            let steps = libm::ceil(span_s / MAX_STEP_S);
            let h = span_s / steps;
            let start_s = self.t_s;
            // The spin at a step's middle and end is its start's times e^(−λh/2), e^(−λh):
            // one exponential a step. Step times by multiplication, not accumulation.
            let decay = self.spin.decay_per_s;
            let (half, full) =
                if decay == 0.0 { (1.0, 1.0) } else { (libm::exp(-0.5 * decay * h), libm::exp(-decay * h)) };
            for i in 0..steps as u64 {
                let spin = self.spin.at(start_s + i as f64 * h);
                self.state = self.rk4_step(&self.state, &[spin, spin * half, spin * full], h);
            }
            self.t_s = t_s;
        }
        self.state
    }

    /// v̇ = g − k ‖u‖ u + a_M(ω(t), u), u = v − w.
    fn acceleration(&self, v: &Vector3<f64>, spin_rad_s: &Vector3<f64>) -> Vector3<f64> {
        let (u, drag) = self.drag(v);
        let a = self.gravity_m_s2 - drag;
        if self.spin.is_zero() {
            return a;
        }
        a + magnus_acceleration(self.lift_factor, self.radius_m, spin_rad_s, &u)
    }

    /// The air's part of v̇ at velocity `v` and spin `spin_rad_s`: −k ‖u‖ u + a_M(ω, u), for
    /// the contact physics, which integrates gravity and contacts itself.
    pub fn air_acceleration(&self, v: &Vector3<f64>, spin_rad_s: &Vector3<f64>) -> Vector3<f64> {
        let (u, drag) = self.drag(v);
        magnus_acceleration(self.lift_factor, self.radius_m, spin_rad_s, &u) - drag
    }

    /// u = v − w and the drag k ‖u‖ u.
    fn drag(&self, v: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let u = v - self.wind_m_s;
        let speed = libm::sqrt(u.x * u.x + u.y * u.y + u.z * u.z);
        (u, u * (self.drag_factor_per_m * speed))
    }

    /// One classical Runge–Kutta step of length `h` from `x` for (p, v), with the spin at the
    /// step's start, middle and end.
    fn rk4_step(&self, x: &BallState, spin: &[Vector3<f64>; 3], h: f64) -> BallState {
        let (p1, v1) = (x.v, self.acceleration(&x.v, &spin[0]));
        let (p2, v2) = {
            let v = x.v + v1 * (0.5 * h);
            (v, self.acceleration(&v, &spin[1]))
        };
        let (p3, v3) = {
            let v = x.v + v2 * (0.5 * h);
            (v, self.acceleration(&v, &spin[1]))
        };
        let (p4, v4) = {
            let v = x.v + v3 * h;
            (v, self.acceleration(&v, &spin[2]))
        };
        BallState {
            p: x.p + (p1 + p2 * 2.0 + p3 * 2.0 + p4) * (h / 6.0),
            v: x.v + (v1 + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0),
        }
    }
}

#[cfg(test)]
mod tests;
