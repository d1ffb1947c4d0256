//! Where the picking pipeline's fruit and pedicels come from: a user's ultralytics pose / seg models, or,
//! for what no model is given, a simulated pick run's oracle (`truss pick`, `truss bench pick`).

use std::path::{Path, PathBuf};

use truss_detect::yolo::{DecodeConfig, RuntimeKind, YoloConfig, YoloModel};

use crate::PipelineError;
use crate::pick::{FruitFinder, NoPedicels, PedicelFinder, PoseModel, SegModel};
use crate::pick_oracle::{OracleFruits, OraclePedicels, OraclePickConfig, has_pick_truth};

/// The models and how to run them.
#[derive(Debug, Clone, PartialEq)]
pub struct FinderSpec {
    /// An ultralytics pose model of fruit with seed 001's 5 keypoints.
    pub pose_model: Option<PathBuf>,
    /// An ultralytics seg model with a pedicel class.
    pub seg_model: Option<PathBuf>,
    /// The models' runtime.
    pub runtime: RuntimeKind,
    /// Runtime threads (0 = all cores).
    pub threads: usize,
    /// Class names replacing the pose model's `names` metadata.
    pub pose_names: Option<Vec<String>>,
    /// Class names replacing the seg model's `names` metadata.
    pub seg_names: Option<Vec<String>>,
    /// The models' confidence threshold.
    pub conf: f32,
}

/// Where each kind of input comes from, for messages and JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FinderSource {
    /// A user's model.
    Model,
    /// The simulated run's truth.
    Oracle,
    /// Nothing (pedicels only: every fruit no_pedicel).
    None,
}

impl FinderSource {
    /// The name `truss pick --json` prints for fruit (`pose model`) or pedicels (`seg model`).
    #[must_use]
    pub fn name(self, model: &'static str) -> &'static str {
        match self {
            Self::Model => model,
            Self::Oracle => "oracle",
            Self::None => "none",
        }
    }
}

/// The finders a [`FinderSpec`] names.
pub struct Finders {
    /// The fruit and their keypoints.
    pub fruits: Box<dyn FruitFinder>,
    /// The pedicels.
    pub pedicels: Box<dyn PedicelFinder>,
    /// Where the fruit come from.
    pub fruit_source: FinderSource,
    /// Where the pedicels come from.
    pub pedicel_source: FinderSource,
}

impl Finders {
    /// The fruit's source by name (`pose model` or `oracle`).
    #[must_use]
    pub fn fruit_name(&self) -> &'static str {
        self.fruit_source.name("pose model")
    }

    /// The pedicels' source by name (`seg model`, `oracle` or `none`).
    #[must_use]
    pub fn pedicel_name(&self) -> &'static str {
        self.pedicel_source.name("seg model")
    }
}

fn load_model(path: &Path, s: &FinderSpec, names: Option<&Vec<String>>) -> Result<YoloModel, PipelineError> {
    if !(0.0..=1.0).contains(&s.conf) {
        return Err(PipelineError::Setting(format!(
            "--conf {} must lie in [0, 1]",
            s.conf
        )));
    }
    let config = YoloConfig {
        runtime: s.runtime,
        threads: s.threads,
        decode: DecodeConfig {
            conf: s.conf,
            ..DecodeConfig::default()
        },
        names: names.cloned(),
    };
    Ok(YoloModel::load(path, &config)?)
}

/// The models `spec` names, or the oracle of `run` (a simulated pick run) for what no model is given;
/// without a pose model or a pick run, an error; without a seg model or a pick run, no pedicels.
///
/// # Errors
/// A model that cannot be loaded or has the wrong layout, a confidence outside [0, 1], no source of fruit,
/// or a pick run whose truth cannot be read.
pub fn finders(spec: &FinderSpec, run: Option<&Path>) -> Result<Finders, PipelineError> {
    let truth = run.filter(|r| has_pick_truth(r));
    let (fruits, fruit_source): (Box<dyn FruitFinder>, _) = match (&spec.pose_model, truth) {
        (Some(p), _) => (
            Box::new(PoseModel::new(load_model(p, spec, spec.pose_names.as_ref())?, p)?),
            FinderSource::Model,
        ),
        (None, Some(run)) => (
            Box::new(OracleFruits::open(run, OraclePickConfig::default())?),
            FinderSource::Oracle,
        ),
        (None, None) => {
            return Err(PipelineError::Setting(
                "no --pose-model: truss pick needs an ultralytics pose model with 5 keypoints, or a simulated \
                 run with picking truth (truss sim --preset pick) for the oracle"
                    .into(),
            ));
        }
    };
    let (pedicels, pedicel_source): (Box<dyn PedicelFinder>, _) = match (&spec.seg_model, truth) {
        (Some(p), _) => (
            Box::new(SegModel::new(load_model(p, spec, spec.seg_names.as_ref())?, p)?),
            FinderSource::Model,
        ),
        (None, Some(run)) => (Box::new(OraclePedicels::open(run)?), FinderSource::Oracle),
        (None, None) => (Box::new(NoPedicels), FinderSource::None),
    };
    Ok(Finders {
        fruits,
        pedicels,
        fruit_source,
        pedicel_source,
    })
}
