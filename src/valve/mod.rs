//! Valve sizing by inverse dynamics (section 5 of the reference paper):
//! end-point trajectories → inverse kinematics → 3-DOF inverse dynamics
//! (Eq. 19) → cylinder forces and motor torques → flows, load pressures and
//! valve pressure drops (Eq. 24–33) → a verdict per valve and the power
//! (Eq. 34–35). The task format is documented in `docs/valve-sizing.md`.
//!
//! ```no_run
//! use sylva::valve::{Task, run};
//! let machine = sylva_codegen::load_machine("model/feric.toml".as_ref()).unwrap();
//! let machine = machine.variant("feric3").unwrap();
//! let setup = Task::from_file("tasks/feric-slope20.toml").unwrap().resolve(&machine).unwrap();
//! let results = run(&setup, &mut |_, _| {}).unwrap();
//! for a in &results[0].actuators {
//!     println!("{}: pass {}, c_min {:?}", a.name, a.verdict.pass, a.verdict.c_min);
//! }
//! ```

pub mod hydraulics;
pub mod ik;
pub mod report;
pub mod run;
pub mod task;
pub mod trajectory;

pub use hydraulics::{OperatingPoint, Supply, Verdict, verdict};
pub use ik::{Arm, IkFailure, IkMethod};
pub use run::{CaseResult, RunError, run_case};
pub use task::{Setup, Task, TaskError};

/// Runs every case of a setup. `progress(done, total)` counts samples over
/// all cases.
pub fn run(
    setup: &Setup,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Vec<CaseResult>, RunError> {
    let total: usize = setup
        .cases
        .iter()
        .map(|c| trajectory::Path::new(&c.waypoints).sample(c.step).len())
        .sum();
    let mut done = 0;
    let mut out = Vec::with_capacity(setup.cases.len());
    for c in &setup.cases {
        let r = run_case(setup, c, &mut |k, _| progress(done + k, total))?;
        done += r.len();
        out.push(r);
    }
    Ok(out)
}
