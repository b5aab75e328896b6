//! The fixed-size path of the built-in (generated) models: finds the
//! generated type behind a `&dyn Model`, so that a simulation can run on
//! stack arrays with static dispatch ([`super::FixedSystem`]).

use crate::{FixedModel, FunctionOps, Model};

/// Work to run with the generated type behind a built-in model.
pub(crate) trait WithFixed {
    /// What the work returns.
    type Output;
    /// Runs the work on the generated model `M`.
    fn run<M: FixedModel<N> + Model, const N: usize>(self, model: &M) -> Self::Output;
}

/// Whether `model` is the built-in `M`. Generated models report their name
/// and their operation counts; interpreted models report no counts, so an
/// interpreted `feric8` (from a TOML file) never matches.
fn is<M: FixedModel<N>, const N: usize>(model: &dyn Model, counts: &[FunctionOps]) -> bool {
    model.dof() == N && model.name() == M::NAME && !counts.is_empty() && model.op_counts() == counts
}

/// Runs `work` on the generated type of `model` if it is a built-in model,
/// otherwise hands `work` back.
pub(crate) fn with_fixed<W: WithFixed>(model: &dyn Model, work: W) -> Result<W::Output, W> {
    use crate::models::{feric3, feric5, feric8};
    macro_rules! each {
        ($($m:ident::$t:ident),*) => {$(
            if is::<$m::$t, { $m::DOF }>(model, &$m::OP_COUNTS) {
                return Ok(work.run(&$m::$t));
            }
        )*};
    }
    each!(feric8::Feric8, feric5::Feric5, feric3::Feric3);
    Err(work)
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Name;
    impl WithFixed for Name {
        type Output = &'static str;
        fn run<M: FixedModel<N> + Model, const N: usize>(self, _: &M) -> &'static str {
            M::NAME
        }
    }

    #[test]
    fn finds_every_built_in_model_and_nothing_else() {
        for m in crate::models::ALL {
            assert_eq!(with_fixed(*m, Name).ok(), Some(m.name()));
        }
        let toml = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("model/feric.toml");
        let interpreted = crate::InterpretedModel::from_file(&toml, None).expect("feric.toml");
        assert_eq!(interpreted.name(), "feric8");
        assert!(with_fixed(&interpreted, Name).is_err());
    }
}
