//! The model a scenario's receding-horizon law runs (`controller.model`): any generated
//! model whose states and inputs are the `visual_servo` model's (the state the control loop
//! builds from poses) and whose parameters include its. The list comes from the kernels crate
//! (`pvfc::kernels::visual_servo_models!`, emitted by the generator from the exports), so a
//! model added to the derivations with that layout is a name a scenario file can give,
//! with its own parameters as `[weights]`, after `cargo xtask regen` and nothing else.
//! [`Model`] and [`ModelParams`] are the file's side (names, typed parameters with serde);
//! the law runs on the library's [`LoopModel`] of the same name, behind its object-safe
//! solver.
//!
//! What does not depend on the model keeps the paper's weights ([`Weights`]), which every
//! listed model's parameters include (the generator lists only those, with the conversion):
//! the passivity law's default gain and the reported cost (29).

use serde::{Deserialize, Serialize};

use pvfc::DynRecedingHorizonController;
use pvfc::cgmres::Settings;
use pvfc::controller::{ControllerError, RecedingHorizonController, Weights};
use pvfc::kernels::{ParameterError, Parameters, parameter_problems};
use pvfc::loop_model::LoopModel;

macro_rules! loop_models {
    ($($name:ident => $module:ident :: $ty:ident [$extra:literal]),* $(,)?) => {
        /// A model the control loop can run, by its name in the derivations (a scenario's
        /// `controller.model`, read as a string only: see the `Deserialize` impl).
        #[allow(non_camel_case_types)]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
        pub enum Model {
            $(
                #[doc = concat!("The generated `", stringify!($name), "` model.")]
                $name,
            )*
        }

        /// The parameters of a [`Model`]: its generated parameter struct, which is the
        /// scenario file's `[weights]` table for that model.
        #[allow(non_camel_case_types)]
        #[derive(Clone, Copy, Debug, PartialEq, Serialize)]
        #[serde(untagged)]
        pub enum ModelParams {
            $(
                #[doc = concat!("Parameters of the `", stringify!($name), "` model.")]
                $name(pvfc::kernels::$module::Params),
            )*
        }

        impl Model {
            /// Every model, the paper's first.
            pub const ALL: &[Model] = &[$(Model::$name),*];

            /// Every model's name, in the order of [`Model::ALL`].
            pub const NAMES: &[&str] = &[$(stringify!($name)),*];

            /// The model's name, as in the derivations and the scenario file.
            pub fn name(self) -> &'static str {
                match self {
                    $(Model::$name => stringify!($name),)*
                }
            }

            /// The model of that name, if there is one.
            pub fn named(name: &str) -> Option<Model> {
                Model::ALL.iter().copied().find(|m| m.name() == name)
            }

            /// Parameters of this model from a slice in the kernels' order (`None` for a
            /// slice of another length).
            pub fn params_from(self, p: &[f64]) -> Option<ModelParams> {
                Some(match self {
                    $(Model::$name => ModelParams::$name(
                        pvfc::kernels::$module::Params::from_array(p.try_into().ok()?),
                    ),)*
                })
            }

            /// The library's description of the model, which builds its solver: the two
            /// lists are made from the same generated list, in its order (tested).
            pub fn loop_model(self) -> &'static LoopModel {
                &LoopModel::all()[self as usize]
            }

            /// Reads a `[weights]` table as this model's parameters: unknown, missing and
            /// mistyped keys are errors of the deserializer, as for every other table.
            pub fn read_params<'de, D: serde::Deserializer<'de>>(
                self,
                table: D,
            ) -> Result<ModelParams, D::Error> {
                Ok(match self {
                    $(Model::$name => ModelParams::$name(
                        pvfc::kernels::$module::Params::deserialize(table)?,
                    ),)*
                })
            }
        }

        impl ModelParams {
            /// The model these parameters are for.
            pub fn model(&self) -> Model {
                match self {
                    $(ModelParams::$name(_) => Model::$name,)*
                }
            }

            /// Every parameter outside the domain its derivation declares, by name.
            pub fn problems(&self) -> Vec<ParameterError> {
                match self {
                    $(ModelParams::$name(p) => parameter_problems(
                        &p.to_array(),
                        &pvfc::kernels::$module::PARAMETER_NAMES,
                        &pvfc::kernels::$module::PARAMETER_DOMAINS,
                    )
                    .collect(),)*
                }
            }

            /// The paper's weights among these parameters (all of them for the paper's
            /// model): the generated conversion, field by field.
            pub fn paper_weights(&self) -> Weights {
                match self {
                    $(ModelParams::$name(p) => Weights::from(*p),)*
                }
            }

            /// The parameters in the kernels' order.
            pub fn to_vec(&self) -> Vec<f64> {
                match self {
                    $(ModelParams::$name(p) => p.to_array().to_vec(),)*
                }
            }
        }
    };
}

pvfc::kernels::visual_servo_models!(loop_models);

impl ModelParams {
    /// The receding-horizon law on this model with these parameters.
    pub fn law(&self, settings: Settings) -> Result<DynRecedingHorizonController, ControllerError> {
        RecedingHorizonController::on(self.model().loop_model(), settings, &self.to_vec())
    }
}

/// A model is named by a string, `model = "visual_servo_depth"`, and by nothing else. The
/// derived impl of an enum would also take serde's externally tagged form of a unit
/// variant, a table `model = { visual_servo = {} }`, which no one means to write and which
/// then reads as a model; here a table, a number or an array is refused with the names.
impl<'de> Deserialize<'de> for Model {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        /// Reads a model's name.
        struct Name;

        impl serde::de::Visitor<'_> for Name {
            type Value = Model;

            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                let quoted: Vec<String> = Model::NAMES.iter().map(|n| format!("`{n}`")).collect();
                write!(
                    f,
                    "a model's name as a string: {}",
                    crate::text::either(&quoted)
                )
            }

            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Model, E> {
                Model::named(v).ok_or_else(|| E::unknown_variant(v, Model::NAMES))
            }
        }

        d.deserialize_str(Name)
    }
}

impl Default for Model {
    /// The paper's model.
    fn default() -> Self {
        Model::visual_servo
    }
}

impl Model {
    /// Whether this is the paper's model, the one its tables were computed with.
    pub fn is_papers(self) -> bool {
        self == Model::default()
    }

    /// The model as a table's text names it: `` `visual_servo` (the paper's) ``, or
    /// `` `visual_servo_depth` (controller.model; the paper's is `visual_servo`) ``, so that
    /// a table of another model's runs cannot pass for the paper's.
    pub fn described(self) -> String {
        if self.is_papers() {
            format!("`{}` (the paper's)", self.name())
        } else {
            format!(
                "`{}` (controller.model; the paper's is `{}`)",
                self.name(),
                Model::default().name()
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_list_is_the_generated_models_with_the_loop_layout() {
        // The control loop's list, in its order (the runtime's test checks what it holds).
        let names: Vec<&str> = Model::ALL.iter().map(|m| m.name()).collect();
        let loop_names: Vec<&str> = pvfc::loop_model::LoopModel::all()
            .iter()
            .map(|m| m.name)
            .collect();
        assert_eq!(names, loop_names);
        assert_eq!(Model::NAMES, names);
        assert_eq!(Model::default(), Model::visual_servo);
        for &m in Model::ALL {
            assert_eq!(m.loop_model().name, m.name());
        }
    }

    #[test]
    fn a_model_is_described_against_the_papers() {
        assert_eq!(
            Model::visual_servo.described(),
            "`visual_servo` (the paper's)"
        );
        assert_eq!(
            Model::visual_servo_depth.described(),
            "`visual_servo_depth` (controller.model; the paper's is `visual_servo`)"
        );
    }

    #[test]
    fn paper_weights_are_the_generated_conversion() {
        // Through `RequiredParams`, as README asks of every test: a block added to the
        // paper's model with a default then needs no edit here.
        let depth = pvfc::kernels::visual_servo_depth::Params::from(
            pvfc::kernels::visual_servo_depth::RequiredParams {
                q_pc: 1.0,
                q_rc: 2.0,
                q_pe: 3.0,
                q_re: 4.0,
                r: core::array::from_fn(|k| 10.0 + k as f64),
                rho: 5.0,
                q_dz: 6.0,
            },
        );
        let w = ModelParams::visual_servo_depth(depth).paper_weights();
        assert_eq!(
            (w.q_pc, w.q_rc, w.q_pe, w.q_re, w.rho),
            (1.0, 2.0, 3.0, 4.0, 5.0)
        );
        assert_eq!(w.r, depth.r);
    }
}
