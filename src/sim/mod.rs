//! Simulation of any [`Model`](crate::Model) (generated or interpreted):
//! integrators (RK4, Dormand–Prince 5(4), a semi-implicit Rosenbrock
//! method), controllers (the paper's PD with gravity feed-forward, open-loop
//! inputs), scenario files, step-response analysis and the figures of the
//! paper's section 6. The format and the numerics are documented in
//! `docs/simulation.md`.
//!
//! ```
//! use sylva::sim::{Scenario, report};
//! let model = sylva::builtin("feric5").unwrap();
//! let scenario = Scenario::parse(
//!     r#"
//!     [simulation]
//!     duration = 0.2
//!     step = 0.01
//!     integrator = "rk4"
//!     [controller]
//!     kind = "pd-gravity"
//!     [controller.joints.swing]
//!     setpoint_deg = 10.0
//!     zeta = 1.0
//!     frequency_hz = 0.15
//!     [controller.joints.boom]
//!     setpoint_deg = -10.0
//!     zeta = 1.0
//!     frequency_hz = 0.34
//!     [controller.joints.stick]
//!     setpoint_deg = -10.0
//!     zeta = 1.0
//!     frequency_hz = 0.34
//!     "#,
//!     "inline.toml",
//! )
//! .unwrap();
//! let setup = scenario.resolve(model).unwrap();
//! let outcome = setup.run(model, &mut |_t| {}).unwrap();
//! assert_eq!(outcome.trajectory.len(), 21);
//! ```

mod error;
mod fixed;

pub mod analysis;
pub mod batch;
pub mod controller;
pub mod integrate;
pub mod modal;
pub mod report;
pub mod run;
pub mod scenario;
pub mod system;

pub use analysis::{Summary, summarize};
pub use batch::run_batch;
pub use controller::{Controller, LanePd, OpenLoop, PdGravity, ScenarioController, Signal};
pub use error::SimError;
pub use integrate::{
    FixedOde, FixedOdeLanes, Method, Stats, integrate, integrate_rk4_fixed, integrate_rk4_lanes,
};
pub use run::{Outcome, Trajectory, simulate, simulate_generic};
pub use scenario::{Scenario, ScenarioError, Setup};
pub use system::{FixedSystem, LaneController, LaneSystem, MechanicalSystem, OdeSystem};
