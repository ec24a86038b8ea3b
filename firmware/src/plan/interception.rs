//! Interception (paper Sec. IV-C): along the predicted trajectory, the catch point the arm
//! reaches with the least effort. A bounded set of candidate times; each must be
//! reachable with the optical axis along −v̂ (looking back along the ball's path) within
//! the joint limits, and is scored by the effort ∫‖p̈‖² of the quintic from the current
//! *planned* state to the ball's position, arriving with the ball's velocity (scaled down
//! if too high) and no acceleration.

use heapless::Vec;
use nalgebra::{SVector, Unit, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use super::{QuinticPath, State};
use crate::config::{ConfigError, require};
use crate::estimate::{EstimateError, Trajectory};
use crate::linalg::damped_pseudo_inverse;
use crate::robot::{Chain, DAMPING_THRESHOLD, JointLimits, MAX_DAMPING, Reach, ReachStatus};

/// Candidates per selection, at most.
pub const MAX_CANDIDATES: u32 = 32;

/// Samples of a candidate path for its peak speed and acceleration.
const PATH_SAMPLES: u32 = 16;

/// How candidates are laid out and judged.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InterceptionConfig {
    /// Candidate times, from `lead_s` ahead on, `spacing_s` apart (≤ 32).
    pub candidates: u32,
    /// The earliest candidate, s ahead of now.
    pub lead_s: f64,
    /// Time between candidates, s.
    pub spacing_s: f64,
    /// The hand arrives with the ball's velocity, scaled down to this speed, m/s.
    pub max_hand_speed_m_s: f64,
    /// No path to a catch may be faster, m/s: the servo could not follow it.
    pub max_path_speed_m_s: f64,
    /// No path to a catch may accelerate harder, m/s²: the servo could not follow it.
    pub max_path_acceleration_m_s2: f64,
    /// Damped least-squares steps of the reachability test.
    pub reach_iterations: u32,
    /// The catch pose's optical axis may be this far off −v̂, deg: the palm then still
    /// faces the ball (the judge allows 45°), and steep balls become reachable.
    pub approach_cone_deg: f64,
    /// At the catch pose the joints may reach this fraction of their speed limits; a
    /// faster arrival velocity is scaled down to it.
    pub arrival_joint_speed_fraction: f64,
    /// The catch region, a world-frame box (m): lower corner. Kinematic reach alone
    /// would accept catches at the floor or inside the robot's own links.
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub region_min_m: [f64; 3],
    /// Its upper corner.
    #[serde(deserialize_with = "crate::config::exact::array")]
    pub region_max_m: [f64; 3],
}

impl Default for InterceptionConfig {
    fn default() -> Self {
        Self {
            candidates: 24,
            lead_s: 0.15,
            spacing_s: 0.02,
            // The servo's speed bound; a path's brief acceleration peak may pass the servo's
            // 20 m/s² at a few mm of lag (campaign sweep, seed 3, 40 throws: a 16 m/s² cap
            // intercepts 75 %, 25 m/s² 88 %, 40 m/s² the same).
            max_hand_speed_m_s: 2.5,
            // Above the servo's 2.5 m/s: a brief peak over it costs a little lag, while a cap
            // at 2.5 m/s declined reachable throws (seed 1, 200 throws: 94 % → 97.5 %
            // intercepted; caps of 3–5 m/s the same).
            max_path_speed_m_s: 3.0,
            max_path_acceleration_m_s2: 25.0,
            reach_iterations: 12,
            approach_cone_deg: 20.0,
            arrival_joint_speed_fraction: 0.7,
            // In front of the arm (z toward the thrower, y up), 0.6–1.7 m high, along the
            // whole track: it holds the simulated thrower's target box with margin.
            region_min_m: [-1.3, 0.6, 0.4],
            region_max_m: [1.3, 1.7, 1.5],
        }
    }
}

impl InterceptionConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        require(
            (1..=MAX_CANDIDATES).contains(&self.candidates),
            "interception.candidates",
            "must be in 1..=32",
        )?;
        require(
            self.lead_s.is_finite() && self.lead_s > 0.0,
            "interception.lead_s",
            "must be finite and > 0",
        )?;
        require(
            self.spacing_s.is_finite() && self.spacing_s > 0.0,
            "interception.spacing_s",
            "must be finite and > 0",
        )?;
        require(
            self.max_hand_speed_m_s.is_finite() && self.max_hand_speed_m_s >= 0.0,
            "interception.max_hand_speed_m_s",
            "must be finite and >= 0",
        )?;
        require(
            self.max_path_speed_m_s.is_finite() && self.max_path_speed_m_s > 0.0,
            "interception.max_path_speed_m_s",
            "must be finite and > 0",
        )?;
        require(
            self.max_path_acceleration_m_s2.is_finite() && self.max_path_acceleration_m_s2 > 0.0,
            "interception.max_path_acceleration_m_s2",
            "must be finite and > 0",
        )?;
        require(
            (1..=50).contains(&self.reach_iterations),
            "interception.reach_iterations",
            "must be in 1..=50",
        )?;
        require(
            (0.0..=45.0).contains(&self.approach_cone_deg),
            "interception.approach_cone_deg",
            "must be in [0, 45]",
        )?;
        require(
            self.arrival_joint_speed_fraction > 0.0 && self.arrival_joint_speed_fraction <= 1.0,
            "interception.arrival_joint_speed_fraction",
            "must be in (0, 1]",
        )?;
        require(
            (0..3).all(|i| self.region_min_m[i].is_finite() && self.region_min_m[i] < self.region_max_m[i]),
            "interception.region_min_m",
            "must be finite and below region_max_m on every axis",
        )?;
        require(
            self.region_max_m.iter().all(|x| x.is_finite()),
            "interception.region_max_m",
            "must be finite",
        )
    }

    /// Whether `p` lies in the catch region.
    pub fn in_region(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| (self.region_min_m[i]..=self.region_max_m[i]).contains(&p[i]))
    }
}

/// The chosen catch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interception<const N: usize> {
    /// Trajectory time of the catch, s.
    pub t_s: f64,
    /// The ball's predicted position then, m (world).
    pub position: Vector3<f64>,
    /// The ball's predicted velocity then, m/s.
    pub ball_velocity: Vector3<f64>,
    /// The hand's velocity on arrival: the ball's, scaled to the speed limit.
    pub hand_velocity: Vector3<f64>,
    /// The optical axis on arrival: −v̂.
    pub approach: Unit<Vector3<f64>>,
    /// The path from the current planned state.
    pub path: QuinticPath,
    /// Its effort ∫‖p̈‖² dt.
    pub effort: f64,
    /// Joint values that reach the catch pose.
    pub q: SVector<f64, N>,
}

/// Where an [`InterceptionSearch`] stands.
#[derive(Clone, Copy, Debug, PartialEq)]
// No heap to box into; the catch is returned by value once per search.
#[allow(clippy::large_enum_variant)]
pub enum SearchStatus<const N: usize> {
    /// Candidates are still being tested.
    Searching,
    /// The least-effort reachable catch.
    Found(Interception<N>),
    /// No candidate is reachable.
    Unreachable,
}

/// The interception choice, sliced: [`InterceptionSearch::new`] lays out the candidates
/// and prices them (closed form, one walk along the flight); [`InterceptionSearch::step`]
/// then runs reachability tests, cheapest candidate first, a bounded number of
/// damped least-squares steps per call, so a tick's share of the search is bounded.
#[derive(Clone, Debug, PartialEq)]
pub struct InterceptionSearch<const N: usize> {
    candidates: Vec<Interception<N>, { MAX_CANDIDATES as usize }>,
    /// The candidate under test, and its solve.
    next: usize,
    solve: Option<Reach<N>>,
    seed: SVector<f64, N>,
    config: InterceptionConfig,
    planned: State<Vector3<f64>>,
    now_s: f64,
    /// At the last candidate the ball still closes on the planned hand: a catch may lie
    /// beyond the candidate window, so "unreachable" means "not yet".
    approaching_beyond: bool,
}

impl<const N: usize> InterceptionSearch<N> {
    /// Candidates after `now_s` (trajectory time), from the planned state `planned`; the
    /// reachability solves start from `seed` (the joints now, or the last catch's).
    pub fn new(
        config: &InterceptionConfig,
        trajectory: &Trajectory,
        now_s: f64,
        planned: &State<Vector3<f64>>,
        seed: &SVector<f64, N>,
    ) -> Result<Self, EstimateError> {
        config.validate()?;
        let mut candidates: Vec<Interception<N>, { MAX_CANDIDATES as usize }> = Vec::new();
        let mut walk = trajectory.walk();
        let mut approaching_beyond = false;
        for k in 0..config.candidates.min(MAX_CANDIDATES) {
            let t = now_s + config.lead_s + f64::from(k) * config.spacing_s;
            let ball = match walk.at(t) {
                Ok(b) => b,
                // Past the model's horizon: no later candidates either.
                Err(EstimateError::TimeOutOfRange { .. }) => {
                    approaching_beyond = false;
                    break;
                }
                Err(e) => return Err(e),
            };
            approaching_beyond = (ball.p - planned.p).dot(&ball.v) < 0.0;
            let speed = ball.v.norm();
            if !(speed > 0.0) || !config.in_region(&ball.p) {
                continue;
            }
            let hand_velocity = ball.v * (config.max_hand_speed_m_s / speed).min(1.0);
            let end = State { p: ball.p, v: hand_velocity, a: Vector3::zeros() };
            let Ok(path) = QuinticPath::new(planned, &end, t - now_s) else { continue };
            let (speed, acceleration) = path.peaks(PATH_SAMPLES);
            if speed > config.max_path_speed_m_s * (1.0 + 1e-9)
                || acceleration > config.max_path_acceleration_m_s2
            {
                continue;
            }
            // The palm faces the ball's velocity relative to the hand: the hand arrives
            // moving along the ball's velocity, so that is −v (or v's, if it matches it).
            let approach = Unit::new_normalize(-ball.v);
            let effort = path.effort();
            // Capacity is the loop bound: this push cannot fail.
            let _ = candidates.push(Interception {
                t_s: t,
                position: ball.p,
                ball_velocity: ball.v,
                hand_velocity,
                approach,
                path,
                effort,
                q: *seed,
            });
        }
        // Cheapest first: the first reachable one is the least-effort catch, usually found
        // after one or two tests instead of one per candidate.
        candidates.sort_unstable_by(|a, b| a.effort.total_cmp(&b.effort).then(a.t_s.total_cmp(&b.t_s)));
        Ok(Self {
            candidates,
            next: 0,
            solve: None,
            seed: *seed,
            config: *config,
            planned: *planned,
            now_s,
            approaching_beyond,
        })
    }

    /// Whether the ball, at the last candidate time, still flies toward the planned hand
    /// position: an unreachable verdict then is only for this window, not the throw.
    pub fn ball_approaching_beyond(&self) -> bool {
        self.approaching_beyond
    }

    /// At most `max_steps` reachability steps (each an FK, a Jacobian and a bounded SVD).
    pub fn step(&mut self, chain: &Chain<N>, limits: &JointLimits<N>, max_steps: u32) -> SearchStatus<N> {
        for _ in 0..max_steps {
            let Some(c) = self.candidates.get(self.next) else { return SearchStatus::Unreachable };
            let (iterations, cone) =
                (self.config.reach_iterations, self.config.approach_cone_deg.to_radians());
            let solve = self
                .solve
                .get_or_insert_with(|| Reach::new(&self.seed, &c.position, &c.approach, cone, iterations));
            match solve.step(chain, limits) {
                ReachStatus::Searching => {}
                ReachStatus::Reached(q) => {
                    let c = Interception { q, ..*c };
                    return SearchStatus::Found(self.arrival_within_joint_speeds(c, chain, limits));
                }
                ReachStatus::Failed => {
                    self.next += 1;
                    self.solve = None;
                }
            }
        }
        if self.next < self.candidates.len() { SearchStatus::Searching } else { SearchStatus::Unreachable }
    }

    /// The most steps a whole search can take: one more than the iterations per candidate.
    pub fn max_total_steps(&self) -> u32 {
        self.candidates.len() as u32 * (self.config.reach_iterations + 1)
    }

    /// The catch with its arrival velocity scaled down, if needed, so that the joints
    /// q̇ = J⁺(q×) [v×; 0] stay within `arrival_joint_speed_fraction` of their limits;
    /// its path re-solved to match.
    fn arrival_within_joint_speeds(
        &self,
        c: Interception<N>,
        chain: &Chain<N>,
        limits: &JointLimits<N>,
    ) -> Interception<N> {
        let Ok((pinv, _)) = damped_pseudo_inverse(&chain.jacobian(&c.q), DAMPING_THRESHOLD, MAX_DAMPING, 40)
        else {
            return c;
        };
        let v = c.hand_velocity;
        let qdot = pinv * Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0);
        let mut scale: f64 = 1.0;
        for i in 0..N {
            let allowed = self.config.arrival_joint_speed_fraction * limits.velocity_max[i];
            if libm::fabs(qdot[i]) > allowed {
                scale = scale.min(allowed / libm::fabs(qdot[i]));
            }
        }
        if scale >= 1.0 {
            return c;
        }
        let hand_velocity = v * scale;
        let end = State { p: c.position, v: hand_velocity, a: Vector3::zeros() };
        match QuinticPath::new(&self.planned, &end, c.t_s - self.now_s) {
            Ok(path) => Interception { hand_velocity, effort: path.effort(), path, ..c },
            Err(_) => c,
        }
    }
}

/// The whole search in one call: the least-effort reachable catch after `now_s`, or
/// `None` — for the CLI, the tests and the benchmark; the catcher slices it.
pub fn select_interception<const N: usize>(
    config: &InterceptionConfig,
    trajectory: &Trajectory,
    now_s: f64,
    planned: &State<Vector3<f64>>,
    chain: &Chain<N>,
    limits: &JointLimits<N>,
    seed: &SVector<f64, N>,
) -> Result<Option<Interception<N>>, EstimateError> {
    let mut search = InterceptionSearch::new(config, trajectory, now_s, planned, seed)?;
    Ok(match search.step(chain, limits, search.max_total_steps()) {
        SearchStatus::Found(c) => Some(c),
        SearchStatus::Searching | SearchStatus::Unreachable => None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::EstimatorConfig;
    use crate::estimate::{BallModel, Params};
    use crate::robot::{home, reach, smart_six_on_track};
    use nalgebra::SMatrix;

    /// The default arm at rest at home: chain, limits, joints and the planned state.
    fn at_home() -> (Chain<7>, JointLimits<7>, SVector<f64, 7>, State<Vector3<f64>>) {
        let (chain, q) = (smart_six_on_track(), home());
        let planned =
            State { p: chain.tool_pose(&q).translation.vector, v: Vector3::zeros(), a: Vector3::zeros() };
        (chain, JointLimits::smart_six_on_track(), q, planned)
    }

    /// A throw from 4.5 m toward the camera's home neighbourhood (drag-free).
    fn trajectory(target: Vector3<f64>) -> Trajectory {
        let p0 = Vector3::new(0.2, 1.7, 4.5);
        let t = 1.0;
        let v0 = (target - p0 - Vector3::new(0.0, -9.81, 0.0) * (0.5 * t * t)) / t;
        let params = Params::from_column_slice(&[p0.x, p0.y, p0.z, v0.x, v0.y, v0.z, 0.0]);
        let model = BallModel::new(&EstimatorConfig::default()).unwrap();
        Trajectory::new(model, params, SMatrix::zeros())
    }

    #[test]
    fn the_least_effort_reachable_candidate_is_chosen() {
        let (chain, limits, q, planned) = at_home();
        let start = planned.p;
        let config = InterceptionConfig::default();
        let traj = trajectory(start + Vector3::new(0.1, 0.0, 0.1));
        let catch = select_interception(&config, &traj, 0.5, &planned, &chain, &limits, &q)
            .unwrap()
            .expect("a catch");
        // The catch pose is reached: camera at the ball, optical axis within the cone of −v̂.
        let pose = chain.tool_pose(&catch.q);
        assert!(
            (pose.translation.vector - catch.position).norm() <= crate::robot::REACH_POSITION_TOLERANCE_M
        );
        let off = libm::acos((pose.rotation * Vector3::z()).dot(&catch.approach).min(1.0));
        assert!(off <= config.approach_cone_deg.to_radians() + crate::robot::REACH_AXIS_TOLERANCE_RAD + 1e-9);
        assert!(catch.hand_velocity.norm() <= config.max_hand_speed_m_s + 1e-12);
        // No other reachable candidate needs less effort (second evaluation, by brute force).
        for k in 0..config.candidates {
            let t = 0.5 + config.lead_s + f64::from(k) * config.spacing_s;
            let ball = traj.at(t).unwrap();
            let axis = Unit::new_normalize(-ball.v);
            let cone = config.approach_cone_deg.to_radians();
            if reach(&chain, &limits, &q, &ball.p, &axis, cone, config.reach_iterations).is_some() {
                let v = ball.v * (config.max_hand_speed_m_s / ball.v.norm()).min(1.0);
                let path = QuinticPath::new(&planned, &State { p: ball.p, v, a: Vector3::zeros() }, t - 0.5)
                    .unwrap();
                assert!(path.effort() >= catch.effort - 1e-12, "candidate {k} is cheaper");
            }
        }
        // The path ends at the catch point with the hand's velocity.
        let end = catch.path.at(catch.t_s - 0.5);
        assert!((end.p - catch.position).norm() < 1e-9 && (end.v - catch.hand_velocity).norm() < 1e-9);
    }

    #[test]
    fn a_window_before_the_ball_arrives_is_not_a_verdict_on_the_throw() {
        // The ball reaches the hand at t = 1 s; the candidates span lead_s … lead_s + 0.46 s.
        let chain = smart_six_on_track();
        let start = chain.tool_pose(&home()).translation.vector;
        let planned = State { p: start, v: Vector3::zeros(), a: Vector3::zeros() };
        let traj = trajectory(start);
        let config = InterceptionConfig::default();
        let approaching = |now_s: f64| {
            InterceptionSearch::<7>::new(&config, &traj, now_s, &planned, &home())
                .unwrap()
                .ball_approaching_beyond()
        };
        // Early: the whole window lies before the arrival.
        assert!(approaching(0.1));
        // Late: the window ends after the ball has passed the hand.
        assert!(!approaching(0.5));
    }

    #[test]
    fn a_sliced_search_finds_the_same_catch_within_its_step_bound() {
        let (chain, limits, q, planned) = at_home();
        let start = planned.p;
        let config = InterceptionConfig::default();
        for target in [Vector3::new(0.1, 0.0, 0.1), Vector3::new(-0.3, 0.2, 0.0), Vector3::new(5.0, 0.0, 0.0)]
        {
            let traj = trajectory(start + target);
            let whole = select_interception(&config, &traj, 0.5, &planned, &chain, &limits, &q).unwrap();
            let mut search = InterceptionSearch::new(&config, &traj, 0.5, &planned, &q).unwrap();
            let bound = search.max_total_steps();
            let mut calls = 0;
            let sliced = loop {
                calls += 1;
                match search.step(&chain, &limits, 1) {
                    SearchStatus::Searching => assert!(calls <= bound, "past the step bound"),
                    SearchStatus::Found(c) => break Some(c),
                    SearchStatus::Unreachable => break None,
                }
            };
            assert_eq!(sliced, whole);
        }
    }

    #[test]
    fn the_arrival_velocity_is_scaled_to_the_joints_speed_limits() {
        let (chain, limits, q, planned) = at_home();
        let start = planned.p;
        let traj = trajectory(start + Vector3::new(0.1, 0.0, 0.1));
        let config = InterceptionConfig {
            max_hand_speed_m_s: 100.0,
            max_path_speed_m_s: 100.0,
            max_path_acceleration_m_s2: 1e3,
            arrival_joint_speed_fraction: 0.2,
            ..Default::default()
        };
        let c = select_interception(&config, &traj, 0.5, &planned, &chain, &limits, &q)
            .unwrap()
            .expect("a catch");
        let (pinv, _) =
            damped_pseudo_inverse(&chain.jacobian(&c.q), DAMPING_THRESHOLD, MAX_DAMPING, 40).unwrap();
        let v = c.hand_velocity;
        let qdot = pinv * Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0);
        assert!((0..7).all(|i| qdot[i].abs() <= 0.2 * limits.velocity_max[i] + 1e-9), "{}", qdot.transpose());
        assert!(
            (0..7).any(|i| (qdot[i].abs() - 0.2 * limits.velocity_max[i]).abs() < 1e-9),
            "not at the bound"
        );
        assert!(v.normalize().dot(&c.ball_velocity.normalize()) > 1.0 - 1e-12, "direction kept");
        let relative = c.ball_velocity - v;
        assert!(c.approach.dot(&-relative.normalize()) > 1.0 - 1e-12, "palm faces the relative velocity");
        let end = c.path.at(c.t_s - 0.5);
        assert!((end.v - v).norm() < 1e-9 && (end.p - c.position).norm() < 1e-9);
    }

    #[test]
    fn a_throw_out_of_reach_has_no_catch() {
        let (chain, limits, q, planned) = at_home();
        // Thrown to land 4 m to the side of the track; the region does not exclude it.
        let traj = trajectory(Vector3::new(5.0, 1.0, 0.5));
        let config =
            InterceptionConfig { region_min_m: [-9.0; 3], region_max_m: [9.0; 3], ..Default::default() };
        let none = select_interception(&config, &traj, 0.5, &planned, &chain, &limits, &q).unwrap();
        assert!(none.is_none());
    }

    #[test]
    fn no_path_to_a_catch_is_faster_than_the_servo_can_follow() {
        let (chain, limits, q, planned) = at_home();
        let start = planned.p;
        // A catch 0.6 m to the side: the earliest candidates need a hard sideways dash.
        let traj = trajectory(start + Vector3::new(0.6, 0.0, 0.0));
        let config = InterceptionConfig::default();
        let catch = select_interception(&config, &traj, 0.5, &planned, &chain, &limits, &q).unwrap();
        let (v, a) = catch.expect("a catch").path.peaks(1000);
        assert!(
            v <= config.max_path_speed_m_s * (1.0 + 1e-6) && a <= config.max_path_acceleration_m_s2 * 1.01
        );
        // Allowed only 1 m/s², no candidate path is feasible.
        let timid = InterceptionConfig { max_path_acceleration_m_s2: 1.0, ..config };
        assert!(select_interception(&timid, &traj, 0.5, &planned, &chain, &limits, &q).unwrap().is_none());
    }

    #[test]
    fn the_catch_stays_in_the_catch_region() {
        let (chain, limits, q, planned) = at_home();
        let start = planned.p;
        // Thrown low, toward the floor just in front of the arm.
        let traj = trajectory(Vector3::new(start.x, 0.0, 0.7));
        // (Path peaks unbounded: only the region is under test.)
        let config = InterceptionConfig {
            max_hand_speed_m_s: 10.0,
            max_path_speed_m_s: 10.0,
            max_path_acceleration_m_s2: 1e3,
            ..Default::default()
        };
        let anywhere = InterceptionConfig { region_min_m: [-9.0; 3], region_max_m: [9.0; 3], ..config };
        let low = select_interception(&anywhere, &traj, 0.6, &planned, &chain, &limits, &q).unwrap();
        // Kinematic reach alone takes a catch below the region's floor …
        assert!(low.is_some_and(|c| c.position.y < 0.6), "{:?}", low.map(|c| c.position));
        // … the region does not.
        let catch = select_interception(&config, &traj, 0.6, &planned, &chain, &limits, &q).unwrap();
        assert!(catch.is_some_and(|c| config.in_region(&c.position)), "{:?}", catch.map(|c| c.position));
    }
}
