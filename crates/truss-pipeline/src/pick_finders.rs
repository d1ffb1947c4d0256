//! Where the picking pipeline's fruit and pedicels come from: truss's bundled pose / seg models, a user's
//! ultralytics exports, a simulated pick run's oracle, or (pedicels) nothing (`truss pick`, `truss bench
//! pick`).

use std::path::{Path, PathBuf};
use std::str::FromStr;

use truss_detect::yolo::{
    BUNDLED_KPT_MODEL, BUNDLED_POSE_MODEL, BUNDLED_SEG_MODEL, DecodeConfig, RuntimeKind, YoloConfig,
    YoloModel, bundled_kpt_model, bundled_pose_model, bundled_seg_model,
};

use crate::PipelineError;
use crate::pick::{FruitFinder, NoPedicels, PedicelFinder, PoseModel, SegModel};
use crate::pick_oracle::{OracleFruits, OraclePedicels, OraclePickConfig, has_pick_truth};
use crate::pick_refine::KeypointRefiner;

/// Which model finds the fruit or the pedicels, as `--pose-model` / `--seg-model` name it.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum ModelChoice {
    /// truss's bundled model (`bundled`, the default).
    #[default]
    Bundled,
    /// A simulated pick run's truth as a model would see it (`oracle`).
    Oracle,
    /// No model (`none`; pedicels only: every fruit `no_pedicel`).
    Nothing,
    /// An ultralytics ONNX export at this path.
    File(PathBuf),
}

impl FromStr for ModelChoice {
    type Err = std::convert::Infallible;

    /// `bundled`, `oracle`, `none`, or else a path (`./oracle` for a file of that name).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s {
            "bundled" => Self::Bundled,
            "oracle" => Self::Oracle,
            "none" => Self::Nothing,
            path => Self::File(PathBuf::from(path)),
        })
    }
}

/// The models and how to run them.
#[derive(Debug, Clone, PartialEq)]
pub struct FinderSpec {
    /// The fruit with seed 001's 5 keypoints: the bundled pose model, an ultralytics pose export, or the
    /// oracle.
    pub pose_model: ModelChoice,
    /// The pedicels: the bundled seg model, an ultralytics seg export with a pedicel class, the oracle, or
    /// none.
    pub seg_model: ModelChoice,
    /// The models' runtime.
    pub runtime: RuntimeKind,
    /// Runtime threads of each model (0 = the cores shared among the models that run: the pose and seg
    /// models run side by side, [`crate::pick::pick_source`]).
    pub threads: usize,
    /// Class names replacing the pose model's `names` metadata.
    pub pose_names: Option<Vec<String>>,
    /// Class names replacing the seg model's `names` metadata.
    pub seg_names: Option<Vec<String>>,
    /// The pose model's confidence threshold ([`FRUIT_CONF`] by default).
    pub conf: f32,
    /// The seg model's confidence threshold ([`PEDICEL_CONF`] by default).
    pub seg_conf: f32,
    /// Whether the pose model also runs on each frame mirrored ([`crate::pick::merge_mirrored`]), when no
    /// keypoint refiner runs after it.
    pub pose_mirror: bool,
    /// The keypoint refiner ([`crate::pick_refine`]): `Bundled` (truss-kpt), `Nothing`, or a file;
    /// `None` picks truss-kpt for the bundled pose model and nothing for a user's, whose keypoints the
    /// simulator-trained refiner has never seen.
    pub refine_model: Option<ModelChoice>,
}

/// Where each kind of input comes from, for messages and JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FinderSource {
    /// truss's bundled model.
    Bundled,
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
            Self::Bundled => "bundled",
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
    /// Where the keypoint refiner comes from ([`FinderSource::None`]: no refiner).
    pub refiner_source: FinderSource,
}

impl Finders {
    /// The fruit's source by name (`bundled`, `pose model` or `oracle`).
    #[must_use]
    pub fn fruit_name(&self) -> &'static str {
        self.fruit_source.name("pose model")
    }

    /// The pedicels' source by name (`bundled`, `seg model`, `oracle` or `none`).
    #[must_use]
    pub fn pedicel_name(&self) -> &'static str {
        self.pedicel_source.name("seg model")
    }

    /// The keypoint refiner's source by name (`bundled`, `refiner model` or `none`).
    #[must_use]
    pub fn refiner_name(&self) -> &'static str {
        self.refiner_source.name("refiner model")
    }
}

/// The pose model's default confidence threshold in picking: 0.5. A fruit scored lower is more often no
/// fruit at all, or a fruit placed so badly its keypoints miss the truth, and still takes a pedicel and
/// a cut. On the tuning pick runs 21–23, against ultralytics' 0.25: the share of `pickable` claims within
/// reach that cut a true fruit's pedicel 81.9% → 86.2% at 0.45, 87.0% at 0.5, 88.1% at 0.55 and 89.2% at
/// 0.65; success 79.1% → 79.6%, 79.6%, 79.4% and 79.1%; keypoint AP50 0.844 until 0.5, 0.841 at 0.55 and
/// 0.829 at 0.65.
pub const FRUIT_CONF: f32 = 0.5;

/// The seg model's default confidence threshold: 0.1. A pedicel counts only where it starts at a fruit's
/// P3 (step 3's matching), so a faint mask away from every fruit costs nothing, while a missed one leaves
/// its fruit `no_pedicel`. On the tuning pick runs 21–23 success was 74.3% at 0.25 (the pose model's
/// threshold), 75.3% at 0.1 and 76.6% at 0.05 with the NMS IoU at 0.45; with it at [`PEDICEL_NMS_IOU`],
/// 77.4% at 0.15 and 77.2% at 0.1 and 0.05 (about one fruit of the 393 with a visible pedicel apart;
/// 0.1 leaves fewer without one).
pub const PEDICEL_CONF: f32 = 0.1;

/// The seg model's NMS IoU: 0.7, ultralytics' own `predict` default. Pedicels are thin and slanted, so
/// the boxes of two pedicels of one truss overlap far more than their masks do, and at the fruit's 0.45
/// NMS can drop one of them (tuning runs 21–23 at conf 0.1: 75.3% success at 0.45, 77.2% at 0.7, 77.7%
/// at 0.85).
pub const PEDICEL_NMS_IOU: f32 = 0.7;

/// Which kind of model a finder loads: its bundled bytes and name.
#[derive(Clone, Copy)]
enum Task {
    Pose,
    Seg,
}

impl Task {
    fn bundled(self) -> (&'static [u8], &'static str) {
        match self {
            Self::Pose => (bundled_pose_model(), BUNDLED_POSE_MODEL),
            Self::Seg => (bundled_seg_model(), BUNDLED_SEG_MODEL),
        }
    }
}

/// Each model's runtime threads: `s.threads`, or for 0 the cores shared among the models `s` names (a
/// pose and a seg model run side by side; an oracle or `none` takes no core).
fn threads_per_model(s: &FinderSpec) -> usize {
    if s.threads > 0 {
        return s.threads;
    }
    let is_model = |c: &ModelChoice| matches!(c, ModelChoice::Bundled | ModelChoice::File(_));
    let models = [&s.pose_model, &s.seg_model]
        .into_iter()
        .filter(|c| is_model(c))
        .count();
    std::thread::available_parallelism().map_or(1, |n| (n.get() / models.max(1)).max(1))
}

/// The model a file `choice` names, or else the bundled one of `task`, with its name for messages and
/// its source.
fn load_model(
    choice: &ModelChoice,
    task: Task,
    s: &FinderSpec,
    names: Option<&Vec<String>>,
) -> Result<(YoloModel, PathBuf, FinderSource), PipelineError> {
    let (flag, decode) = match task {
        // One fruit per place: a fruit scored as both classes is one fruit (class-agnostic NMS).
        Task::Pose => (
            "--conf",
            DecodeConfig {
                conf: s.conf,
                agnostic: true,
                ..DecodeConfig::default()
            },
        ),
        Task::Seg => (
            "--seg-conf",
            DecodeConfig {
                conf: s.seg_conf,
                iou: PEDICEL_NMS_IOU,
                ..DecodeConfig::default()
            },
        ),
    };
    if !(0.0..=1.0).contains(&decode.conf) {
        return Err(PipelineError::Setting(format!(
            "{flag} {} must lie in [0, 1]",
            decode.conf
        )));
    }
    let config = YoloConfig {
        runtime: s.runtime,
        threads: threads_per_model(s),
        decode,
        names: names.cloned(),
    };
    if let ModelChoice::File(p) = choice {
        return Ok((YoloModel::load(p, &config)?, p.clone(), FinderSource::Model));
    }
    let (bytes, name) = task.bundled();
    Ok((
        YoloModel::from_bytes(bytes, Path::new(name), &config)?,
        PathBuf::from(name),
        FinderSource::Bundled,
    ))
}

/// The keypoint refiner `spec` names for a pose model from `source`.
fn refiner(
    spec: &FinderSpec,
    source: FinderSource,
) -> Result<(Option<KeypointRefiner>, FinderSource), PipelineError> {
    let auto = if source == FinderSource::Bundled {
        ModelChoice::Bundled
    } else {
        ModelChoice::Nothing
    };
    let threads = threads_per_model(spec);
    match spec.refine_model.as_ref().unwrap_or(&auto) {
        ModelChoice::Nothing => Ok((None, FinderSource::None)),
        ModelChoice::Bundled => Ok((
            Some(KeypointRefiner::from_bytes(
                bundled_kpt_model(),
                Path::new(BUNDLED_KPT_MODEL),
                spec.runtime,
                threads,
            )?),
            FinderSource::Bundled,
        )),
        ModelChoice::File(p) => Ok((
            Some(KeypointRefiner::load(p, spec.runtime, threads)?),
            FinderSource::Model,
        )),
        ModelChoice::Oracle => Err(PipelineError::Setting(
            "--refine-model oracle: the oracle's keypoints are the truth already; use --pose-model oracle"
                .into(),
        )),
    }
}

/// The pick run's oracle, or an error naming the flag that asked for it.
fn truth<'a>(run: Option<&'a Path>, flag: &str) -> Result<&'a Path, PipelineError> {
    run.filter(|r| has_pick_truth(r)).ok_or_else(|| {
        PipelineError::Setting(format!(
            "{flag} oracle needs a simulated run with picking truth (truss sim --preset pick); give a model \
             instead (or leave {flag} out for the bundled one)"
        ))
    })
}

/// The finders `spec` names; `run` is the run directory the frames come from (the oracle needs a
/// simulated pick run).
///
/// # Errors
/// A model that cannot be loaded or has the wrong layout, a confidence outside [0, 1], `--pose-model
/// none`, or the oracle without a pick run (or with one whose truth cannot be read).
pub fn finders(spec: &FinderSpec, run: Option<&Path>) -> Result<Finders, PipelineError> {
    let mut refiner_source = FinderSource::None;
    let (fruits, fruit_source): (Box<dyn FruitFinder>, _) = match &spec.pose_model {
        ModelChoice::Oracle => (
            Box::new(OracleFruits::open(
                truth(run, "--pose-model")?,
                OraclePickConfig::default(),
            )?),
            FinderSource::Oracle,
        ),
        ModelChoice::Nothing => {
            return Err(PipelineError::Setting(
                "--pose-model none: truss pick needs fruit; leave the flag out for the bundled pose model"
                    .into(),
            ));
        }
        choice => {
            let (model, name, source) = load_model(choice, Task::Pose, spec, spec.pose_names.as_ref())?;
            // With a refiner, whose crops place the keypoints, the pose model's mirrored second look
            // adds nothing measurable (docs/pick.md), so it runs once.
            let (refine, from) = refiner(spec, source)?;
            refiner_source = from;
            let pose = PoseModel::new(model, &name, spec.pose_mirror && refine.is_none())?;
            (Box::new(pose.with_refiner(refine)), source)
        }
    };
    let (pedicels, pedicel_source): (Box<dyn PedicelFinder>, _) = match &spec.seg_model {
        ModelChoice::Oracle => (
            Box::new(OraclePedicels::open(truth(run, "--seg-model")?)?),
            FinderSource::Oracle,
        ),
        ModelChoice::Nothing => (Box::new(NoPedicels), FinderSource::None),
        choice => {
            let (model, name, source) = load_model(choice, Task::Seg, spec, spec.seg_names.as_ref())?;
            (Box::new(SegModel::new(model, &name)?), source)
        }
    };
    Ok(Finders {
        fruits,
        pedicels,
        fruit_source,
        pedicel_source,
        refiner_source,
    })
}
