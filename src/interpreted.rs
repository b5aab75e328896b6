//! A model evaluated at run time from any TOML: the same Newton–Euler
//! recursion as the generator, run on `f64`.

use crate::model::{Coordinate, DimensionError, FunctionOps, JointType, Model, Role, check_len};
use std::path::Path;
use sylva_codegen::{Dynamics, JointKind, Machine, ModelError};

/// An interpreted model: no code generation, no recompiling.
#[derive(Clone, Debug)]
pub struct InterpretedModel {
    dynamics: Dynamics,
    names: Vec<String>,
    kinds: Vec<(JointType, Role)>,
}

/// Why an interpreted model could not be made.
#[derive(Debug)]
pub enum LoadError {
    /// The TOML is invalid.
    Model(ModelError),
    /// The variant does not exist.
    UnknownVariant {
        /// Asked for.
        name: String,
        /// Available.
        available: Vec<String>,
    },
}

impl std::fmt::Display for LoadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LoadError::Model(e) => write!(f, "{e}"),
            LoadError::UnknownVariant { name, available } => write!(
                f,
                "no variant `{name}` in this model; available: {}",
                available.join(", ")
            ),
        }
    }
}

impl std::error::Error for LoadError {}

impl InterpretedModel {
    /// Loads a TOML file; `variant` selects a reduced model defined in it.
    pub fn from_file(path: impl AsRef<Path>, variant: Option<&str>) -> Result<Self, LoadError> {
        let m = sylva_codegen::load_machine(path.as_ref()).map_err(LoadError::Model)?;
        let m = match variant {
            None => m,
            Some(v) if v == m.name => m,
            Some(v) => match m.variant(v) {
                Some(vm) => vm,
                None => {
                    let mut available = vec![m.name.clone()];
                    available.extend(m.variants.iter().map(|x| x.name.clone()));
                    return Err(LoadError::UnknownVariant {
                        name: v.to_string(),
                        available,
                    });
                }
            },
        };
        Ok(Self::from_machine(m))
    }

    /// Wraps a resolved machine.
    pub fn from_machine(machine: Machine) -> Self {
        let dynamics = Dynamics::new(machine);
        let m = dynamics.machine();
        let (names, kinds) = dynamics
            .free()
            .iter()
            .map(|&i| {
                let j = &m.joints[i];
                let kind = match j.kind {
                    JointKind::Revolute => JointType::Revolute,
                    JointKind::Prismatic => JointType::Prismatic,
                };
                let role = match j.role {
                    sylva_codegen::Role::Actuated => Role::Actuated,
                    sylva_codegen::Role::Passive => Role::Passive,
                    sylva_codegen::Role::SpringDamper { .. } => Role::SpringDamper,
                };
                (j.name.clone(), (kind, role))
            })
            .unzip();
        InterpretedModel {
            dynamics,
            names,
            kinds,
        }
    }

    /// The underlying dynamics (machine, free coordinates, preload).
    pub fn dynamics(&self) -> &Dynamics {
        &self.dynamics
    }

    fn check(&self, argument: &'static str, s: &[f64]) -> Result<(), DimensionError> {
        check_len(argument, s.len(), self.dof())
    }
}

fn copy(out: &mut [f64], v: &[f64]) {
    out.copy_from_slice(v);
}

impl Model for InterpretedModel {
    fn name(&self) -> &str {
        &self.dynamics.machine().name
    }
    fn dof(&self) -> usize {
        self.dynamics.dof()
    }
    fn coordinate(&self, i: usize) -> Option<Coordinate<'_>> {
        let (joint, role) = *self.kinds.get(i)?;
        Some(Coordinate {
            name: &self.names[i],
            joint,
            role,
        })
    }
    fn op_counts(&self) -> &[FunctionOps] {
        &[]
    }
    fn mass_matrix(&self, q: &[f64], m: &mut [f64]) -> Result<(), DimensionError> {
        self.check("q", q)?;
        check_len("m", m.len(), self.dof() * self.dof())?;
        let mm = self.dynamics.mass_matrix(q);
        for (o, v) in m.iter_mut().zip(mm.iter().flatten()) {
            *o = *v;
        }
        Ok(())
    }
    fn coriolis(&self, q: &[f64], qd: &[f64], v: &mut [f64]) -> Result<(), DimensionError> {
        self.check("q", q)?;
        self.check("qd", qd)?;
        self.check("v", v)?;
        copy(v, &self.dynamics.coriolis(q, qd));
        Ok(())
    }
    fn gravity(&self, q: &[f64], g: &mut [f64]) -> Result<(), DimensionError> {
        self.check("q", q)?;
        self.check("g", g)?;
        copy(g, &self.dynamics.gravity(q));
        Ok(())
    }
    fn joint_forces(&self, q: &[f64], qd: &[f64], f: &mut [f64]) -> Result<(), DimensionError> {
        self.check("q", q)?;
        self.check("qd", qd)?;
        self.check("f", f)?;
        copy(f, &self.dynamics.joint_forces(q, qd));
        Ok(())
    }
    fn inverse_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) -> Result<(), DimensionError> {
        self.check("q", q)?;
        self.check("qd", qd)?;
        self.check("qdd", qdd)?;
        self.check("tau", tau)?;
        copy(tau, &self.dynamics.inverse_dynamics(q, qd, qdd));
        Ok(())
    }
    fn forward_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        qdd: &mut [f64],
    ) -> Result<(), DimensionError> {
        self.check("q", q)?;
        self.check("qd", qd)?;
        self.check("tau", tau)?;
        self.check("qdd", qdd)?;
        copy(qdd, &self.dynamics.forward_dynamics(q, qd, tau));
        Ok(())
    }
}
