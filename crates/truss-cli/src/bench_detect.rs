//! `truss bench detect`: a YOLO model's preprocessing, inference and decoding per 1280x720 frame on each
//! runtime built in, and Python onnxruntime's inference on the same model, input and thread count.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use truss_core::RgbImage;
use truss_detect::yolo::{RuntimeKind, StageTimes, YoloConfig, YoloModel};
use truss_sim::{Preset, SimConfig, Simulation};

/// Flags of `truss bench detect`.
#[derive(Args)]
pub struct BenchDetectArgs {
    /// The ONNX model (default: the bundled model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// The frame (PNG / JPEG); default: frame 150 of the demo row (row-short, seed 7, 1280x720), rendered.
    #[arg(long)]
    frame: Option<PathBuf>,
    /// Timed runs per measurement (the median is reported), after 3 warm-up runs.
    #[arg(long, default_value_t = 20)]
    repeat: usize,
    /// Runtime threads, the same for every runtime (0 = all cores).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// A Python with numpy and onnxruntime, to time Python onnxruntime in the same run.
    #[arg(long)]
    onnxruntime_python: Option<PathBuf>,
}

/// Warm-up runs before timing: the first runs allocate and fault in the weights.
const WARM_UP: usize = 3;

/// Times the model's stages on `rgb`, median of `repeat` runs each.
fn time_stages(model: &mut YoloModel, rgb: &RgbImage, repeat: usize) -> Result<StageTimes> {
    let mut objects = Vec::new();
    let mut runs = Vec::with_capacity(repeat);
    for i in 0..WARM_UP + repeat {
        objects.clear();
        let t = model.detect_timed(rgb, &mut objects)?;
        if i >= WARM_UP {
            runs.push(t);
        }
    }
    let median = |f: fn(&StageTimes) -> f64| {
        let mut v: Vec<f64> = runs.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    Ok(StageTimes {
        preprocess_s: median(|t| t.preprocess_s),
        inference_s: median(|t| t.inference_s),
        decode_s: median(|t| t.decode_s),
    })
}

/// Python onnxruntime's inference time (median ms) on the input tensor stored at `input`.
const ORT_PYTHON_TIMER: &str = r#"
import sys, time, numpy as np, onnxruntime as ort
model, raw, h, w, repeat, threads = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), int(sys.argv[6])
x = np.fromfile(raw, dtype=np.float32).reshape(1, 3, h, w)
o = ort.SessionOptions(); o.intra_op_num_threads = threads; o.inter_op_num_threads = 1
o.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
s = ort.InferenceSession(model, o, providers=["CPUExecutionProvider"])
name = s.get_inputs()[0].name
for _ in range(3): s.run(None, {name: x})
t = []
for _ in range(repeat):
    a = time.perf_counter(); s.run(None, {name: x}); t.append((time.perf_counter() - a) * 1e3)
print(sorted(t)[len(t) // 2])
"#;

/// Runs `truss bench detect`.
pub fn bench_detect(args: &BenchDetectArgs) -> Result<()> {
    let repeat = args.repeat.max(1);
    let rgb = match &args.frame {
        Some(p) => truss_io::read_rgb_image(p)?,
        None => {
            let sim = Simulation::new(SimConfig::preset(Preset::from_name("row-short")?, 7))?;
            let plan = sim
                .plan()
                .get(150)
                .copied()
                .context("the demo row has 150 frames")?;
            sim.render(&plan).frame.rgb
        }
    };
    let threads = if args.threads == 0 {
        std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
    } else {
        args.threads
    };
    // The model file: Python needs a path, so the bundled model is written out once.
    let model_path = match &args.model {
        Some(p) => p.clone(),
        None => {
            let p = std::env::temp_dir().join(format!("truss-bench-detect-{}.onnx", std::process::id()));
            std::fs::write(&p, crate::detector::bundled_model())?;
            p
        }
    };
    println!(
        "truss bench detect: {} on a {}x{} frame, {threads} thread(s), median of {repeat} runs (ms)",
        model_path.display(),
        rgb.width(),
        rgb.height()
    );
    println!(
        "| runtime | preprocess | inference | decode | total | frames/s | inference vs Python onnxruntime |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let mut input_size = None;
    let python_ms = match &args.onnxruntime_python {
        Some(py) => {
            let cfg = YoloConfig {
                threads,
                ..YoloConfig::default()
            };
            let mut model = YoloModel::load(&model_path, &cfg)?;
            let (input, _) = model.preprocess(&rgb);
            let raw = std::env::temp_dir().join(format!("truss-bench-detect-{}.f32", std::process::id()));
            let bytes: Vec<u8> = input.iter().flat_map(|v| v.to_le_bytes()).collect();
            std::fs::write(&raw, bytes)?;
            let (w, h) = model.input_size();
            input_size = Some((w, h));
            let o = std::process::Command::new(py)
                .arg("-c")
                .arg(ORT_PYTHON_TIMER)
                .arg(&model_path)
                .arg(&raw)
                .args([h, w, repeat, threads].map(|v| v.to_string()))
                .env(truss_detect::yolo::TELEMETRY_VAR, "1")
                .output()
                .with_context(|| format!("running {}", py.display()))?;
            let _ = std::fs::remove_file(&raw);
            if !o.status.success() {
                bail!(
                    "the onnxruntime timer failed: {}",
                    String::from_utf8_lossy(&o.stderr).trim()
                );
            }
            Some(
                String::from_utf8_lossy(&o.stdout)
                    .trim()
                    .parse::<f64>()
                    .context("parsing the timer's output")?,
            )
        }
        None => None,
    };
    for runtime in [RuntimeKind::Tract, RuntimeKind::Ort] {
        let cfg = YoloConfig {
            runtime,
            threads,
            ..YoloConfig::default()
        };
        let mut model = match YoloModel::load(&model_path, &cfg) {
            Ok(m) => m,
            Err(e) => {
                println!("| {} | not run: {e} | | | | | |", runtime.name());
                continue;
            }
        };
        let t = time_stages(&mut model, &rgb, repeat)?;
        let (pre, inf, dec) = (t.preprocess_s * 1e3, t.inference_s * 1e3, t.decode_s * 1e3);
        let vs = python_ms.map_or_else(|| "-".to_owned(), |p| format!("{:.2}x", inf / p));
        println!(
            "| {} | {pre:.2} | {inf:.2} | {dec:.2} | {:.2} | {:.1} | {vs} |",
            runtime.name(),
            pre + inf + dec,
            1e3 / (pre + inf + dec)
        );
    }
    if let (Some(p), Some((w, h))) = (python_ms, input_size) {
        println!("| Python onnxruntime | | {p:.2} | | | | 1.00x |");
        println!("(input {w}x{h})");
    }
    if args.model.is_none() {
        let _ = std::fs::remove_file(&model_path);
    }
    Ok(())
}
