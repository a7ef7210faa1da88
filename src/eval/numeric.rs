//! The numerics that decide the devkit's last digits (spec nuscenes-eval §9): numpy's pairwise
//! mean, `np.interp`, the recall grid, the devkit's distance arithmetic, quaternion slerp.

/// numpy's pairwise summation (`np.add.reduce` on a contiguous f64 array).
pub fn pairwise_sum(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        let mut s = 0.0;
        for &x in a {
            s += x;
        }
        s
    } else if n <= 128 {
        let mut r = [0.0f64; 8];
        r.copy_from_slice(&a[..8]);
        let m = n - n % 8;
        let mut i = 8;
        while i < m {
            for k in 0..8 {
                r[k] += a[i + k];
            }
            i += 8;
        }
        let mut s = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &x in &a[m..] {
            s += x;
        }
        s
    } else {
        let half = n / 2;
        let n2 = half - half % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
}

/// `np.mean` of a non-empty list.
pub fn np_mean(a: &[f64]) -> f64 {
    pairwise_sum(a) / a.len() as f64
}

/// The mean of the values that are not NaN, NaN when there are none (`np.nanmean`, which also
/// gives NaN for an all-NaN list).
pub fn np_nanmean(a: &[f64]) -> f64 {
    let vals: Vec<f64> = a.iter().copied().filter(|v| !v.is_nan()).collect();
    if vals.is_empty() {
        f64::NAN
    } else {
        np_mean(&vals)
    }
}

/// `np.interp(x, xp, fp, right=NaN)` for strictly increasing `xp`.
pub fn np_interp(x: f64, xp: &[f64], fp: &[f64]) -> f64 {
    let n = xp.len();
    if x > xp[n - 1] {
        return f64::NAN;
    }
    if x < xp[0] {
        return fp[0];
    }
    // j: last index with xp[j] <= x.
    let j = xp.partition_point(|&v| v <= x) - 1;
    if j == n - 1 || xp[j] == x {
        return fp[j];
    }
    let slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    slope * (x - xp[j]) + fp[j]
}

/// `np.linspace(0.1, 1, 40).round(12)`: the recall levels of the 40 thresholds.
pub fn recall_grid() -> [f64; 40] {
    let (start, stop, num) = (0.1f64, 1.0f64, 40usize);
    let step = (stop - start) / (num - 1) as f64;
    let mut g = [0.0; 40];
    for (i, v) in g.iter_mut().enumerate() {
        let y = i as f64 * step + start;
        *v = (y * 1e12).round_ties_even() / 1e12;
    }
    // linspace sets the endpoint exactly; round(12) keeps it.
    g[num - 1] = stop;
    g
}

/// Centre distance as scikit-learn's `euclidean_distances` computes it through OpenBLAS on the
/// machine the golden files were made on (spec §9.1). `n` and `m` are the matrix sizes of the pass.
#[inline]
pub fn devkit_distance(g: [f64; 2], p: [f64; 2], n: usize, m: usize) -> f64 {
    let xx = g[0] * g[0] + g[1] * g[1];
    let yy = p[0] * p[0] + p[1] * p[1];
    let dot = if (n == 1) != (m == 1) { g[0].mul_add(p[0], g[1] * p[1]) } else { g[1].mul_add(p[1], g[0] * p[0]) };
    (((-2.0 * dot) + xx) + yy).max(0.0).sqrt()
}

/// The geometric distance (`--distance hypot`).
#[inline]
pub fn hypot_distance(g: [f64; 2], p: [f64; 2]) -> f64 {
    (g[0] - p[0]).hypot(g[1] - p[1])
}

/// pyquaternion's `Quaternion.slerp(q0, q1, amount)` on [w, x, y, z] (only for display: no metric uses it).
pub fn slerp(q0: [f64; 4], q1: [f64; 4], t: f64) -> [f64; 4] {
    let norm = |q: [f64; 4]| {
        let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        if n > 0.0 {
            q.map(|v| v / n)
        } else {
            q
        }
    };
    let (a, mut b) = (norm(q0), norm(q1));
    let mut dot: f64 = (0..4).map(|k| a[k] * b[k]).sum();
    if dot < 0.0 {
        b = b.map(|v| -v);
        dot = -dot;
    }
    if dot > 0.9995 {
        let r: [f64; 4] = std::array::from_fn(|k| a[k] + t * (b[k] - a[k]));
        return norm(r);
    }
    let theta0 = dot.clamp(-1.0, 1.0).acos();
    let theta = theta0 * t;
    let (s0, s1) = ((theta0 - theta).sin() / theta0.sin(), theta.sin() / theta0.sin());
    std::array::from_fn(|k| s0 * a[k] + s1 * b[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairwise_sum_matches_numpy_order() {
        // np.add.reduce(np.full(9, 0.1)) == 0.9 (pairwise), while a naive sum gives 0.8999999999999999.
        let a = [0.1f64; 9];
        let naive: f64 = a.iter().fold(0.0, |s, x| s + x);
        assert_eq!(naive, 0.8999999999999999);
        assert_eq!(pairwise_sum(&a), 0.9);
        assert_eq!(pairwise_sum(&[]), 0.0);
        // Large lists split recursively; the sum of 1..=300 is exact either way.
        let b: Vec<f64> = (1..=300).map(|v| v as f64).collect();
        assert_eq!(pairwise_sum(&b), 45150.0);
    }

    #[test]
    fn interp_edges() {
        let xp = [0.25, 0.5, 0.75];
        let fp = [0.9, 0.5, 0.3];
        assert_eq!(np_interp(0.1, &xp, &fp), 0.9);
        assert_eq!(np_interp(0.5, &xp, &fp), 0.5);
        assert_eq!(np_interp(0.75, &xp, &fp), 0.3);
        assert!(np_interp(0.8, &xp, &fp).is_nan());
        assert!((np_interp(0.375, &xp, &fp) - 0.7).abs() < 1e-15);
    }

    #[test]
    fn recall_grid_values() {
        let g = recall_grid();
        assert_eq!(g[0], 0.1);
        assert_eq!(g[39], 1.0);
        // Values from numpy 1.26: np.linspace(0.1, 1, 40).round(12)[1] and [38].
        assert_eq!(g[1], 0.123076923077);
        assert_eq!(g[38], 0.976923076923);
    }

    #[test]
    fn devkit_distance_examples() {
        // Spec §10 W5.
        assert_eq!(devkit_distance([1234.5678, 7.0], [1236.5678, 7.0], 1, 1), 2.0000000000582077);
        assert_eq!(devkit_distance([1000.0, 7.0], [1002.0, 7.0], 1, 1), 2.0);
        assert_eq!(devkit_distance([400.1, 7.0], [402.1, 7.0], 1, 1), 2.0);
    }
}
