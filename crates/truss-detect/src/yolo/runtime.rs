//! The ONNX runtimes a YOLO model runs on: tract (pure Rust, the default) and ONNX Runtime (feature `ort`,
//! loaded at run time from `ORT_DYLIB_PATH`).

use std::path::Path;

use super::decode::Tensor;
use crate::DetectError;

/// Which runtime runs a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RuntimeKind {
    /// tract: pure Rust, nothing to install.
    #[default]
    Tract,
    /// ONNX Runtime through the `ort` crate (cargo feature `ort`, library from `ORT_DYLIB_PATH`).
    Ort,
}

impl RuntimeKind {
    /// Parses `tract` or `ort` (as [`str::parse`] does).
    ///
    /// # Errors
    /// [`DetectError::UnknownRuntime`] for any other name.
    pub fn parse(name: &str) -> Result<Self, DetectError> {
        name.parse()
    }

    /// The runtime's name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Tract => "tract",
            Self::Ort => "ort",
        }
    }
}

impl std::str::FromStr for RuntimeKind {
    type Err = DetectError;

    fn from_str(name: &str) -> Result<Self, DetectError> {
        match name {
            "tract" => Ok(Self::Tract),
            "ort" => Ok(Self::Ort),
            _ => Err(DetectError::UnknownRuntime {
                name: name.to_owned(),
            }),
        }
    }
}

impl std::fmt::Display for RuntimeKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A loaded model, ready to run on inputs of one size; `Send`, so that two models run side by side.
pub trait Runtime: Send {
    /// The input's `(width, height)` (`[1, 3, height, width]`).
    fn input_size(&self) -> (usize, usize);
    /// The output shapes, as the model declares them for that input.
    fn output_shapes(&self) -> Vec<Vec<usize>>;
    /// A metadata property of the model (`names`, `kpt_shape`, `imgsz`, ...).
    fn metadata(&self, key: &str) -> Option<String>;
    /// Runs the model on `input` (`[1, 3, height, width]`, row-major) and returns its outputs in order.
    ///
    /// # Errors
    /// [`DetectError::Inference`] with the runtime's error.
    fn run(&mut self, input: &[f32]) -> Result<Vec<Tensor>, DetectError>;
}

/// The variable that stops ONNX Runtime's PyPI builds from sending telemetry; it must be `1` before the
/// library loads, which `truss` does first thing in `main`.
pub const TELEMETRY_VAR: &str = "ORT_DISABLE_TELEMETRY";

/// Input side used when a model's input size is dynamic and its metadata does not say (ultralytics' default).
pub const DEFAULT_INPUT_SIDE: usize = 640;

/// `[h, w]` or `h` from ultralytics' `imgsz` metadata.
#[cfg_attr(not(any(feature = "tract", feature = "ort")), allow(dead_code))]
pub(super) fn parse_imgsz(text: &str) -> Option<(usize, usize)> {
    let nums: Vec<usize> = text
        .trim_matches(|c: char| c == '[' || c == ']' || c == '(' || c == ')' || c.is_whitespace())
        .split(',')
        .map(|s| s.trim().parse().ok())
        .collect::<Option<_>>()?;
    match nums.as_slice() {
        [s] => Some((*s, *s)),
        [h, w] => Some((*w, *h)),
        _ => None,
    }
}

/// The input `(width, height)` truss feeds a model whose input declares `declared` (`None` for a
/// dimension that is not fixed): truss feeds `[1, 3, height, width]` images, so a fixed batch other than 1
/// or a fixed channel count other than 3 is refused with the shapes; a fixed height and width are used,
/// else `imgsz` (the model's metadata), else [`DEFAULT_INPUT_SIDE`].
#[cfg_attr(not(any(feature = "tract", feature = "ort")), allow(dead_code))]
pub(super) fn checked_input_size(
    declared: &[Option<usize>],
    imgsz: Option<(usize, usize)>,
) -> Result<(usize, usize), String> {
    let fallback = imgsz.unwrap_or((DEFAULT_INPUT_SIDE, DEFAULT_INPUT_SIDE));
    if declared.is_empty() {
        return Ok(fallback);
    }
    let shown: Vec<String> = declared
        .iter()
        .map(|d| d.map_or_else(|| "?".to_owned(), |d| d.to_string()))
        .collect();
    let refuse = |why: &str| {
        Err(format!(
            "the model's input has shape [{}] ({why}); truss feeds it [1, 3, height, width] RGB images",
            shown.join(", ")
        ))
    };
    match declared {
        [b, c, h, w] => {
            if b.is_some_and(|b| b != 1) {
                return refuse("a batch other than 1");
            }
            if c.is_some_and(|c| c != 3) {
                return refuse("not 3 colour channels");
            }
            match (h, w) {
                (Some(0), _) | (_, Some(0)) => refuse("an empty image"),
                (Some(h), Some(w)) => Ok((*w, *h)),
                _ => Ok(fallback),
            }
        }
        _ => refuse("not 4 dimensions"),
    }
}

/// Number of threads for a runtime: `threads`, or all cores when 0.
fn thread_count(threads: usize) -> usize {
    if threads > 0 {
        threads
    } else {
        std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
    }
}

/// Loads `path` on `kind` with `threads` threads (0 = all cores).
///
/// # Errors
/// [`DetectError::Model`] when the file cannot be read or the runtime cannot start or load it,
/// [`DetectError::NotOnnx`], or [`DetectError::RuntimeNotBuilt`].
pub fn load(path: &Path, kind: RuntimeKind, threads: usize) -> Result<Box<dyn Runtime>, DetectError> {
    let bytes = std::fs::read(path).map_err(|e| DetectError::Model {
        path: path.to_owned(),
        message: format!("cannot read the model: {e}"),
    })?;
    load_bytes(&bytes, path, kind, threads)
}

/// Loads a model held in memory (`path` only names it in errors).
///
/// # Errors
/// As [`load`].
pub fn load_bytes(
    bytes: &[u8],
    path: &Path,
    kind: RuntimeKind,
    threads: usize,
) -> Result<Box<dyn Runtime>, DetectError> {
    if !looks_like_onnx(bytes) {
        return Err(DetectError::NotOnnx {
            path: path.to_owned(),
        });
    }
    let loaded = match kind {
        RuntimeKind::Tract => tract::load(bytes),
        RuntimeKind::Ort => ort_rt::load(bytes, thread_count(threads)),
    };
    // The runtimes' own failures are about this file: name it.
    loaded.map_err(|e| match e {
        Load::Failed(message) => DetectError::Model {
            path: path.to_owned(),
            message,
        },
        Load::NotBuilt => DetectError::RuntimeNotBuilt { runtime: kind },
    })
}

/// Why a runtime did not load a model.
enum Load {
    /// The runtime's error, as text.
    #[cfg_attr(not(any(feature = "tract", feature = "ort")), allow(dead_code))]
    Failed(String),
    /// The runtime is not built into this truss (unused when both are).
    #[cfg_attr(all(feature = "tract", feature = "ort"), allow(dead_code))]
    NotBuilt,
}

/// Whether `bytes` start like a serialised ONNX `ModelProto`: protobuf field 1 (`ir_version`, varint) or,
/// for writers that order fields differently, another of its first fields with a valid wire type.
fn looks_like_onnx(bytes: &[u8]) -> bool {
    // ModelProto fields: 1 ir_version (varint), 2 producer_name, 3 producer_version, 4 domain (strings),
    // 5 model_version (varint), 6 doc_string, 7 graph, 8 opset_import (length-delimited).
    matches!(
        bytes.first(),
        Some(0x08 | 0x12 | 0x1a | 0x22 | 0x28 | 0x32 | 0x3a | 0x42)
    ) && bytes.len() > 16
}

#[cfg(feature = "tract")]
mod tract {
    use tract_onnx::prelude::*;
    use tract_onnx::tract_hir::infer::Factoid;

    use super::{Load, Runtime, Tensor, checked_input_size, parse_imgsz};
    use crate::DetectError;

    /// A model on tract, optimised for one input size.
    pub(super) struct TractRuntime {
        plan: TypedSimpleState,
        size: (usize, usize),
        outputs: Vec<Vec<usize>>,
        metadata: std::collections::HashMap<String, String>,
    }

    /// tract's error as one line.
    fn text(e: &TractError) -> String {
        format!("{e:#}").replace('\n', " ")
    }

    /// Loads on tract, which runs one thread (its multi-threaded matrix products need a feature that
    /// scales poorly on 2 cores), so the thread count does not apply.
    pub(super) fn load(bytes: &[u8]) -> Result<Box<dyn Runtime>, Load> {
        let onnx = tract_onnx::onnx();
        let model = onnx
            .model_for_read(&mut &bytes[..])
            .map_err(|e| Load::Failed(format!("tract cannot load the model: {}", text(&e))))?;
        let metadata: std::collections::HashMap<String, String> = model
            .properties
            .iter()
            .filter_map(|(k, v)| {
                let key = k.strip_prefix("onnx.metadata_props.")?;
                let view = v.try_as_plain_ram().ok()?;
                let value = view.to_scalar::<String>().ok()?.clone();
                Some((key.to_owned(), value))
            })
            .collect();
        let fact = model
            .input_fact(0)
            .map_err(|e| Load::Failed(format!("the model has no input: {}", text(&e))))?;
        let declared: Vec<Option<usize>> = fact
            .shape
            .dims()
            .map(|d| {
                d.concretize()
                    .and_then(|d| d.as_i64())
                    .and_then(|d| usize::try_from(d).ok())
            })
            .collect();
        let imgsz = metadata.get("imgsz").and_then(|s| parse_imgsz(s));
        let size = checked_input_size(&declared, imgsz).map_err(Load::Failed)?;
        let model = model
            .with_input_fact(0, f32::fact([1, 3, size.1, size.0]).into())
            .and_then(InferenceModelExt::into_optimized)
            .map_err(|e| {
                Load::Failed(format!(
                    "tract cannot prepare the model for a 1x3x{}x{} input: {}",
                    size.1,
                    size.0,
                    text(&e)
                ))
            })?;
        let outputs = (0..model.outputs.len())
            .map(|i| {
                model
                    .output_fact(i)
                    .ok()
                    .and_then(|f| f.shape.as_concrete().map(<[usize]>::to_vec))
                    .unwrap_or_default()
            })
            .collect();
        let plan = model
            .into_runnable()
            .and_then(|p| p.spawn())
            .map_err(|e| Load::Failed(format!("tract cannot plan the model: {}", text(&e))))?;
        Ok(Box::new(TractRuntime {
            plan,
            size,
            outputs,
            metadata,
        }))
    }

    impl Runtime for TractRuntime {
        fn input_size(&self) -> (usize, usize) {
            self.size
        }

        fn output_shapes(&self) -> Vec<Vec<usize>> {
            self.outputs.clone()
        }

        fn metadata(&self, key: &str) -> Option<String> {
            self.metadata.get(key).cloned()
        }

        fn run(&mut self, input: &[f32]) -> Result<Vec<Tensor>, DetectError> {
            let (w, h) = self.size;
            let fail = |e: &TractError| DetectError::Inference { message: text(e) };
            let tensor =
                tract_onnx::prelude::Tensor::from_shape(&[1, 3, h, w], input).map_err(|e| fail(&e))?;
            self.plan
                .run(tvec!(tensor.into()))
                .map_err(|e| fail(&e))?
                .iter()
                .map(|t| {
                    let view = t.try_as_plain_ram().map_err(|e| fail(&e))?;
                    let data = view.as_slice::<f32>().map_err(|e| fail(&e))?;
                    Ok(Tensor {
                        shape: t.shape().to_vec(),
                        data: data.to_vec(),
                    })
                })
                .collect()
        }
    }
}

#[cfg(not(feature = "tract"))]
mod tract {
    use super::{Load, Runtime};

    pub(super) fn load(_: &[u8]) -> Result<Box<dyn Runtime>, Load> {
        Err(Load::NotBuilt)
    }
}

#[cfg(feature = "ort")]
mod ort_rt {
    use std::path::Path;
    use std::sync::OnceLock;

    use ort::session::Session;
    use ort::session::builder::GraphOptimizationLevel;
    use ort::value::TensorRef;

    use super::{Load, Runtime, TELEMETRY_VAR, Tensor, checked_input_size, parse_imgsz};
    use crate::DetectError;

    /// The variable naming the ONNX Runtime library.
    const DYLIB_VAR: &str = "ORT_DYLIB_PATH";

    /// What to do when the library is missing.
    const HOW_TO_GET_IT: &str = "pip download onnxruntime==1.32.0 --no-deps --only-binary=:all:, unzip it and set \
         ORT_DYLIB_PATH to onnxruntime/capi/libonnxruntime.so.1.32.0";

    /// ONNX Runtime's environment, created once per process.
    static ENVIRONMENT: OnceLock<Result<ort::environment::Environment, String>> = OnceLock::new();

    fn environment() -> Result<&'static ort::environment::Environment, String> {
        ENVIRONMENT
            .get_or_init(|| {
                let path = std::env::var_os(DYLIB_VAR)
                    .ok_or_else(|| format!("--runtime ort needs the ONNX Runtime library: {HOW_TO_GET_IT}"))?;
                if !Path::new(&path).is_file() {
                    return Err(format!(
                        "ORT_DYLIB_PATH={} is not a file: {HOW_TO_GET_IT}",
                        Path::new(&path).display()
                    ));
                }
                // The PyPI builds report telemetry unless this variable is set before the library loads
                // (measured: `with_telemetry(false)` is not enough); a greenhouse robot does not phone home.
                if std::env::var(TELEMETRY_VAR).as_deref() != Ok("1") {
                    return Err(format!(
                        "{TELEMETRY_VAR}=1 must be set before ONNX Runtime loads (it stops the PyPI library's \
                         telemetry): set it in the environment or at the start of main"
                    ));
                }
                ort::init_from(&path)
                    .map_err(|e| e.to_string())
                    .and_then(|b| b.with_name("truss").with_telemetry(false).build().map_err(|e| e.to_string()))
                    .map_err(|e| format!("cannot load ONNX Runtime from {}: {e}; {HOW_TO_GET_IT}", Path::new(&path).display()))
            })
            .as_ref()
            .map_err(Clone::clone)
    }

    pub(super) struct OrtRuntime {
        session: Session,
        size: (usize, usize),
        input_name: String,
    }

    pub(super) fn load(bytes: &[u8], threads: usize) -> Result<Box<dyn Runtime>, Load> {
        let env = environment().map_err(Load::Failed)?;
        let fail =
            |e: &dyn std::fmt::Display| Load::Failed(format!("ONNX Runtime cannot load the model: {e}"));
        let session = Session::builder(env)
            .map_err(|e| fail(&e))?
            .with_optimization_level(GraphOptimizationLevel::All)
            .map_err(|e| fail(&e))?
            .with_intra_threads(threads)
            .map_err(|e| fail(&e))?
            .commit_from_memory(bytes)
            .map_err(|e| fail(&e))?;
        let input = session
            .inputs()
            .first()
            .ok_or_else(|| Load::Failed("the model has no input".into()))?;
        let input_name = input.name().to_owned();
        let declared: Vec<Option<usize>> = input
            .dtype()
            .tensor_shape()
            .map(|s| s.iter().map(|&d| usize::try_from(d).ok()).collect())
            .unwrap_or_default();
        let meta = session.metadata().ok().and_then(|m| m.custom("imgsz"));
        let imgsz = meta.as_deref().and_then(parse_imgsz);
        let size = checked_input_size(&declared, imgsz).map_err(Load::Failed)?;
        Ok(Box::new(OrtRuntime {
            session,
            size,
            input_name,
        }))
    }

    impl Runtime for OrtRuntime {
        fn input_size(&self) -> (usize, usize) {
            self.size
        }

        fn output_shapes(&self) -> Vec<Vec<usize>> {
            self.session
                .outputs()
                .iter()
                .map(|o| {
                    o.dtype()
                        .tensor_shape()
                        .map(|s| s.iter().map(|&d| usize::try_from(d).unwrap_or(0)).collect())
                        .unwrap_or_default()
                })
                .collect()
        }

        fn metadata(&self, key: &str) -> Option<String> {
            self.session.metadata().ok()?.custom(key)
        }

        fn run(&mut self, input: &[f32]) -> Result<Vec<Tensor>, DetectError> {
            let (w, h) = self.size;
            let fail = |e: &dyn std::fmt::Display| DetectError::Inference {
                message: e.to_string(),
            };
            let tensor = TensorRef::from_array_view(([1usize, 3, h, w], input)).map_err(|e| fail(&e))?;
            self.session
                .run(ort::inputs![self.input_name.as_str() => tensor])
                .map_err(|e| fail(&e))?
                .values()
                .map(|v| {
                    let (shape, data) = v.try_extract_tensor::<f32>().map_err(|e| fail(&e))?;
                    Ok(Tensor {
                        shape: shape.iter().map(|&d| usize::try_from(d).unwrap_or(0)).collect(),
                        data: data.to_vec(),
                    })
                })
                .collect()
        }
    }
}

#[cfg(not(feature = "ort"))]
mod ort_rt {
    use super::{Load, Runtime};

    pub(super) fn load(_: &[u8], _: usize) -> Result<Box<dyn Runtime>, Load> {
        Err(Load::NotBuilt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imgsz_metadata_in_its_forms() {
        assert_eq!(parse_imgsz("[384, 640]"), Some((640, 384)));
        assert_eq!(parse_imgsz("640"), Some((640, 640)));
    }

    #[test]
    fn inputs_truss_cannot_feed_are_refused_with_their_shape() {
        let fixed = |d: &[usize]| d.iter().map(|&d| Some(d)).collect::<Vec<_>>();
        assert_eq!(
            checked_input_size(&fixed(&[1, 3, 100, 120]), None),
            Ok((120, 100))
        );
        assert_eq!(
            checked_input_size(&[Some(1), Some(3), None, None], Some((320, 320))),
            Ok((320, 320))
        );
        assert_eq!(
            checked_input_size(&[], None),
            Ok((DEFAULT_INPUT_SIDE, DEFAULT_INPUT_SIDE))
        );
        let e = checked_input_size(&fixed(&[1, 1, 100, 100]), None)
            .err()
            .unwrap_or_default();
        assert!(e.contains("[1, 1, 100, 100]") && e.contains("channels"), "{e}");
        assert!(checked_input_size(&fixed(&[2, 3, 640, 640]), None).is_err());
        assert!(checked_input_size(&fixed(&[1, 3, 640]), None).is_err());
        assert!(checked_input_size(&fixed(&[1, 3, 0, 640]), None).is_err());
        assert_eq!(parse_imgsz("[a, 3]"), None);
    }
}
