//! Score update: the paper's score refinement. Each frame ĉ = c − σ; on a match c = f(ĉ, s).

use super::config::UpdateFn;

/// f(ĉ, s), evaluated in f64 with exactly the reference's grouping (spec §6).
pub fn update(f: UpdateFn, c_hat: f64, s: f64) -> f64 {
    match f {
        UpdateFn::Overwrite => s,
        UpdateFn::Addition => (s + c_hat).clamp(0.0, 1.0),
        UpdateFn::Max => s.max(c_hat),
        UpdateFn::Multiplication => 1.0 - (1.0 - s) * (1.0 - c_hat),
        UpdateFn::ParallelAddition => {
            let (a, b) = (1.0 - s, 1.0 - c_hat);
            let den = a + b;
            // 0/0 at s = ĉ = 1: the limit is 1 (the reference would emit NaN, defect D6).
            if den == 0.0 {
                1.0
            } else {
                1.0 - (a * b) / den
            }
        }
    }
}

/// Decay on the matched path: clamped to [0, 1] (quirk Q5).
pub fn decay_matched(c: f64, sigma: f64) -> f64 {
    (c - sigma).clamp(0.0, 1.0)
}

/// Decay on the unmatched path: one subtraction per missed frame, not clamped (spec §6, §14.4).
pub fn decay_unmatched(c: f64, sigma: f64) -> f64 {
    c - sigma
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn formulas_on_known_values() {
        assert_eq!(update(UpdateFn::Overwrite, 0.9, 0.3), 0.3);
        assert_eq!(update(UpdateFn::Addition, 0.7, 0.6), 1.0);
        assert_eq!(update(UpdateFn::Max, 0.7, 0.6), 0.7);
        assert!((update(UpdateFn::Multiplication, 0.5, 0.5) - 0.75).abs() < 1e-15);
        // 1 - (0.5*0.5)/(0.5+0.5) = 0.75
        assert!((update(UpdateFn::ParallelAddition, 0.5, 0.5) - 0.75).abs() < 1e-15);
        assert_eq!(update(UpdateFn::ParallelAddition, 1.0, 1.0), 1.0);
    }

    #[test]
    fn repeated_subtraction_is_not_multiplication() {
        // Spec §14.4 / golden scene E8.
        let mut c = 0.5;
        for _ in 0..3 {
            c = decay_unmatched(c, 0.1);
        }
        assert_eq!(c, 0.20000000000000004);
        assert!(c > 0.2);
        let k = std::hint::black_box(3.0);
        assert!(0.5 - k * 0.1 < 0.2);
    }

    #[test]
    fn matched_decay_is_clamped_and_unmatched_is_not() {
        assert_eq!(decay_matched(0.1, 0.2), 0.0);
        assert!(decay_unmatched(0.1, 0.2) < 0.0);
    }

    proptest! {
        // The paper's claim for the four refining functions: the result is at least as confident
        // as either input and stays a probability.
        #[test]
        fn refining_functions_never_lower_confidence(c in 0.0f64..=1.0, s in 0.0f64..=1.0) {
            for f in [UpdateFn::Addition, UpdateFn::Max, UpdateFn::Multiplication, UpdateFn::ParallelAddition] {
                let r = update(f, c, s);
                prop_assert!((0.0..=1.0).contains(&r), "{f:?}({c}, {s}) = {r}");
                // One ulp of slack: 1 − (1−s)(1−c) is rounded.
                let lo = c.max(s);
                prop_assert!(r >= lo - 2.0 * f64::EPSILON, "{f:?}({c}, {s}) = {r} < {lo}");
            }
        }
    }
}
