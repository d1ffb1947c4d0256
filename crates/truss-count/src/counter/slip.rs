//! The odometry-slip vote (beyond the paper): where a wheel slipped, the fruit seen in the previous frame
//! vote, from where this frame's fruit boxes lie against their predictions, for the error of the last
//! step; a clear window of agreeing votes corrects the odometry from then on.

use truss_core::FrameIndex;

use super::TrussCounter;
use super::assoc::Scratch;
use crate::tuple::Tuple;

/// Half the width of the window of travel in which fruit votes agree on the odometry's error, metres: the
/// oracle's box jitter (5% of the size per edge) moves a 60-110 px fruit box's centre by about 3-5 px
/// between two frames, 1.6-3 mm at 0.45 m.
const SLIP_VOTE_HALF_WIDTH_M: f64 = 0.003;
/// Fewest agreeing fruit votes that can call a slip (one or two are a stray box lining up by chance).
const MIN_SLIP_VOTES: usize = 3;

impl TrussCounter {
    /// Step 4's correction: where the fruit show that the odometry erred over the step from the previous
    /// frame, the error is added to the odometry from now on, this frame's tuples move to the corrected
    /// robot position, and the tracks and fruit tracks are predicted there again. Returns the robot's
    /// position, `s` or the corrected one.
    pub(super) fn correct_slip(
        &mut self,
        frame: FrameIndex,
        previous_frame: Option<FrameIndex>,
        mut s: f64,
        tuples: &mut [Tuple],
        sc: &mut Scratch,
    ) -> f64 {
        if let Some(previous) = previous_frame
            && let Some(ds) = self.odometry_error(previous, tuples, sc)
        {
            self.odometry_offset_m += ds;
            self.summary.odometry_correction_m += ds.abs();
            s += ds;
            for t in tuples.iter_mut() {
                t.odometry_m = s;
            }
            self.predict_live(sc, s);
            self.predict_fruit_boxes(frame, s, sc);
        }
        s
    }

    /// The odometry's error over the step from frame `previous`, metres, when the fruit clearly show one.
    /// Steps: 1. every fruit seen in the previous frame votes, for each of this frame's fruit boxes level
    /// with its prediction, the travel that would put the prediction on that box (boxes cut by the image
    /// border, this frame's or the track's last, do not vote: their centres move less than the fruit);
    /// 2. the densest window of votes wins; 3. it is a slip only if it holds at least [`MIN_SLIP_VOTES`],
    /// more than twice the votes of the window around zero (a normal step), and lies beyond the noise.
    /// Reads this frame's fruit and the fruit tracks' predictions from `sc` ([`Self::predict_fruit_boxes`]).
    fn odometry_error(&self, previous: FrameIndex, tuples: &[Tuple], sc: &mut Scratch) -> Option<f64> {
        let (c, fx) = (&self.config, self.k.fx);
        // 1. Votes, on the centres of this frame's fruit boxes clear of the border.
        sc.vote_centres.clear();
        sc.vote_centres.extend(sc.obs.iter().filter_map(|&(t, j)| {
            let b = &tuples[t].fruits[j].bbox;
            self.inside_image(b).then(|| b.center())
        }));
        sc.votes.clear();
        for (&i, p) in sc.fruit_live.iter().zip(&sc.fruit_predicted) {
            let f = &self.fruits[i];
            if f.last_frame != previous || !self.inside_image(&f.bbox) {
                continue;
            }
            let (pu, pv) = p.center();
            let level = 0.5 * p.width().max(p.height());
            let metres_per_px = f.centre_depth_m(fx) / fx;
            for &(u, v) in &sc.vote_centres {
                // Objects move left as the robot moves on: a box left of its prediction means the robot
                // went further than the odometry says.
                let travel = -f64::from(u - pu) * metres_per_px;
                if (v - pv).abs() <= level && travel.abs() <= c.max_correction_m {
                    sc.votes.push(travel);
                }
            }
        }
        // 2. The densest window: (first vote, count) of the window starting at `lo`.
        let votes = &mut sc.votes;
        votes.sort_unstable_by(f64::total_cmp);
        let window = |lo: f64| {
            let start = votes.partition_point(|&v| v < lo);
            (
                start,
                votes.partition_point(|&v| v <= lo + 2.0 * SLIP_VOTE_HALF_WIDTH_M) - start,
            )
        };
        let (mut best, mut error) = (0, 0.0);
        for &lo in votes.iter() {
            let (start, n) = window(lo);
            if n > best {
                // The window's median (the mean of the middle two when even).
                (best, error) = (n, 0.5 * (votes[start + (n - 1) / 2] + votes[start + n / 2]));
            }
        }
        // 3. A clear slip.
        let (_, normal) = window(-SLIP_VOTE_HALF_WIDTH_M);
        (best >= MIN_SLIP_VOTES && best > 2 * normal && error.abs() >= c.min_correction_m).then_some(error)
    }
}
