//! The colour detector on frames of short simulated rows, against the simulator's exact ground truth
//! (tight boxes of every visible truss and fruit): recall, precision and maturity class above modest bars.

#![allow(clippy::unwrap_used, clippy::panic)] // test helpers fail loudly on broken fixtures

use truss_core::Detection;
use truss_detect::{ColorConfig, ColorDetector, Detector};
use truss_io::GtBox;
use truss_sim::{LightingPreset, Preset, SimConfig, Simulation};

/// IoU at which a detection matches a true box (seed 000's MOTA uses 0.5 too).
const IOU: f32 = 0.5;

/// Counted truth: target-ridge objects at least half visible and not cut by the border.
fn counted(g: &GtBox) -> bool {
    g.ridge == 0 && g.visibility >= 0.5 && !g.cut
}

#[derive(Default, Debug)]
struct Tally {
    tp: u32,
    fp: u32,
    fn_: u32,
    class_right: u32,
}

/// Greedy matching in score order; detections overlapping uncounted truth (other ridges, mostly hidden,
/// cut) are neither right nor wrong.
fn tally(dets: &[Detection], truth: &[GtBox], fruit: bool, t: &mut Tally) {
    let mut d: Vec<&Detection> = dets.iter().filter(|d| d.class.is_fruit() == fruit).collect();
    d.sort_by(|a, b| b.score.total_cmp(&a.score));
    let all: Vec<&GtBox> = truth.iter().filter(|g| g.class.is_fruit() == fruit).collect();
    let mut used = vec![false; all.len()];
    for det in d {
        let best = (0..all.len())
            .filter(|&i| !used[i] && counted(all[i]))
            .map(|i| (i, det.bbox.iou(&all[i].bbox)))
            .filter(|&(_, iou)| iou >= IOU)
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, _)) = best {
            used[i] = true;
            t.tp += 1;
            t.class_right += u32::from(all[i].class == det.class);
        } else if !all.iter().any(|g| det.bbox.iou(&g.bbox) >= IOU) {
            t.fp += 1;
        }
    }
    t.fn_ += (0..all.len()).filter(|&i| counted(all[i]) && !used[i]).count() as u32;
}

#[test]
fn finds_most_fruit_and_trusses_of_simulated_rows() {
    let (mut fruit, mut truss) = (Tally::default(), Tally::default());
    for (seed, lighting) in [
        (31, LightingPreset::Noon),
        (32, LightingPreset::Evening),
        (33, LightingPreset::Morning),
    ] {
        let mut c = SimConfig::preset(Preset::RowShort, seed);
        c.lighting = lighting;
        c.length_m = 1.0;
        let sim = Simulation::new(c).unwrap();
        let gate = 0.70; // the counter's default depth gate (CountConfig::max_depth_m)
        let mut detector = ColorDetector::new(ColorConfig::default(), sim.camera().intrinsics, gate);
        let mut out = Vec::new();
        for plan in sim.plan().iter().step_by(12) {
            let f = sim.render(plan);
            out.clear();
            detector.detect(&f.frame, &mut out).unwrap();
            tally(&out, &f.objects, true, &mut fruit);
            tally(&out, &f.objects, false, &mut truss);
        }
    }
    eprintln!("fruit {fruit:?}\ntruss {truss:?}");
    let p = |t: &Tally| f64::from(t.tp) / f64::from((t.tp + t.fp).max(1));
    let r = |t: &Tally| f64::from(t.tp) / f64::from((t.tp + t.fn_).max(1));
    assert!(fruit.tp + fruit.fn_ > 100, "too few fruit to judge: {fruit:?}");
    // The defaults favour fruit recall over precision (partly hidden fruit count; fragments are kept out
    // of truss chaining), so the bars are asymmetric. Measured on these frames: recall 0.73, precision 0.66.
    assert!(r(&fruit) >= 0.65 && p(&fruit) >= 0.6, "fruit {fruit:?}");
    let class_accuracy = f64::from(fruit.class_right) / f64::from(fruit.tp.max(1));
    assert!(
        class_accuracy >= 0.9,
        "maturity right on {class_accuracy:.3} of matched fruit"
    );
    assert!(truss.tp + truss.fn_ > 10, "too few trusses to judge: {truss:?}");
    assert!(r(&truss) >= 0.25 && p(&truss) >= 0.25, "trusses {truss:?}");
}
