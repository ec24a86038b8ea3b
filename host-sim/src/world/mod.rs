//! The simulated world, written apart from the firmware's models and richer than them
//! (docs/design.md §6): the ball's true flight, the thrower, the hand camera and its pictures.
//!
//! Transcendentals go through `libm`, so a seed gives the same world on every platform.

pub mod arm;
pub mod ball;
pub mod camera;
pub mod contact;
pub mod hand;
pub mod hand_geometry;
pub mod judge;
pub mod noise;
pub mod render;
pub mod scenario;
pub mod sensor;
pub mod throw;
pub mod thrower;
