#![allow(clippy::unwrap_used, missing_docs)]
use truss_core::lab_from_srgb;
use truss_sim::scene::{Kind, unlabel};
use truss_sim::{LightingPreset, Preset, SimConfig, Simulation};

fn pct(v: &mut Vec<f64>) -> String {
    if v.is_empty() { return "-".into(); }
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let q = |p: f64| v[((v.len() - 1) as f64 * p) as usize];
    format!("{:7.2} {:7.2} {:7.2} {:7.2} {:7.2} {:7.2} {:7.2}", q(0.01), q(0.05), q(0.25), q(0.5), q(0.75), q(0.95), q(0.99))
}

#[test]
#[ignore]
fn stats() {
    for lighting in [LightingPreset::Morning, LightingPreset::Noon, LightingPreset::Evening] {
        let mut c = SimConfig::preset(Preset::RowShort, 5);
        c.lighting = lighting;
        c.length_m = 2.0;
        let s = Simulation::new(c).unwrap();
        let scene = s.scene();
        // kind idx: 0 bg,1 ground,2 leaf,3 stem,4 ped,5 mature,6 immature
        let names = ["bg", "ground", "leaf", "stem", "ped", "mature", "immature"];
        let nf = 11;
        let mut feats: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); nf]; 7];
        for plan in s.plan().iter().step_by(40) {
            let f = s.render(plan);
            let rgb = f.frame.rgb.as_bytes();
            for (i, &lab) in f.rendered.labels.iter().enumerate() {
                if i % 7 != 0 { continue; }
                if f.rendered.depth_m[i] > 0.7 { continue; }
                let (kind, idx) = unlabel(lab);
                let k = match kind {
                    Kind::Background => 0, Kind::Ground => 1, Kind::Leaf => 2, Kind::Stem => 3, Kind::Peduncle => 4,
                    Kind::Fruit => if scene.truth.fruits[idx].mature { 5 } else { 6 },
                };
                let p = [rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]];
                let l = lab_from_srgb(p);
                let (r, g, b) = (f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                let fv = [l.l, l.a, l.b, l.b.atan2(l.a).to_degrees(), l.a.hypot(l.b), (r - b) / g.max(1.0), b / g.max(1.0), r / g.max(1.0), l.b / l.l.max(1.0), l.b - 0.25 * l.l, l.b + 0.3 * (l.a + 20.0)];
                for j in 0..nf { feats[k][j].push(fv[j]); }
            }
        }
        println!("=== {lighting:?}");
        let fnames = ["L", "a", "b", "hue", "chroma", "(r-b)/g", "b/g", "r/g", "b/L", "b-0.25L", "b+0.3(a+20)"];
        for j in 0..nf {
            if j < 8 && j != 2 { continue; }
            println!("-- {}", fnames[j]);
            for k in 0..7 {
                println!("{:9} n={:7} {}", names[k], feats[k][j].len(), pct(&mut feats[k][j]));
            }
        }
    }
}
