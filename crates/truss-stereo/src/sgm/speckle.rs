//! Step 4's last part: the speckle filter (OpenCV's `filterSpeckles`).

use super::Disparity;

/// Removes connected regions (4-neighbours whose disparities differ by at most `max_diff`) of at most
/// `max_size` pixels, as OpenCV's `filterSpeckles`.
pub(super) fn filter_speckles(disp: &mut Disparity, max_size: usize, max_diff: i32) {
    let (w, h) = (disp.width as usize, disp.height as usize);
    let invalid = disp.invalid;
    let data = &mut disp.data;
    // Whether a pixel belongs to a region already traced.
    let mut seen = vec![false; w * h];
    let mut stack = Vec::new();
    let mut region = Vec::new();
    for start in 0..w * h {
        if data[start] == invalid || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        region.clear();
        while let Some(p) = stack.pop() {
            region.push(p);
            let (x, y) = (p % w, p / w);
            let v = i32::from(data[p]);
            let mut visit = |q: usize| {
                if !seen[q] && data[q] != invalid && (i32::from(data[q]) - v).abs() <= max_diff {
                    seen[q] = true;
                    stack.push(q);
                }
            };
            if x > 0 {
                visit(p - 1);
            }
            if x + 1 < w {
                visit(p + 1);
            }
            if y > 0 {
                visit(p - w);
            }
            if y + 1 < h {
                visit(p + w);
            }
        }
        if region.len() <= max_size {
            for &p in &region {
                data[p] = invalid;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speckles_are_removed() {
        let mut d = Disparity {
            width: 10,
            height: 10,
            invalid: -16,
            data: vec![160; 100],
        };
        d.data[55] = 800;
        filter_speckles(&mut d, 4, 32);
        assert_eq!(d.data[55], -16);
        assert_eq!(d.data[0], 160);
    }
}
