//! Lifecycle and object death: the active counter, min-hits output rule, max-age and the
//! deletion threshold (spec §7).

use super::config::TrackerConfig;
use super::trace::DeathReason;

/// Active counter of a birth. With no tracklets to match (M = 0) births start at H and ignore
/// det-th (quirk Q2); otherwise a birth is active iff its score is above det-th.
pub fn birth_active(cfg: &TrackerConfig, s: f64, no_tracklets: bool) -> u32 {
    if no_tracklets {
        cfg.min_hits
    } else {
        u32::from(s > cfg.det_th)
    }
}

/// Decision for an unmatched tracklet whose score has already been decayed to `c`.
/// `age` is its age before this miss. Returns the new (age, active) or why it dies.
pub fn coast(cfg: &TrackerConfig, age: u32, active: u32, c: f64) -> Result<(u32, u32), DeathReason> {
    if cfg.age_kills() && cfg.max_age.is_some_and(|a| age >= a) {
        return Err(DeathReason::MaxAge);
    }
    if cfg.score_kills() && c <= cfg.dlt_th {
        return Err(DeathReason::Score);
    }
    let active = if c > cfg.active_th { active + 1 } else { 0 };
    Ok((age + 1, active))
}

/// Output rule: written iff active ≥ H (the class filter is applied by the caller).
pub fn is_output(cfg: &TrackerConfig, active: u32) -> bool {
    active >= cfg.min_hits
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracker::config::{Lifecycle, Preset};

    #[test]
    fn max_age_three_survives_two_misses() {
        let cfg = TrackerConfig::preset(Preset::CountBased);
        let (a1, _) = coast(&cfg, 1, 1, 0.9).unwrap();
        let (a2, _) = coast(&cfg, a1, 0, 0.9).unwrap();
        assert_eq!(coast(&cfg, a2, 0, 0.9), Err(DeathReason::MaxAge));
    }

    #[test]
    fn deletion_threshold_is_strict() {
        let mut cfg = TrackerConfig::preset(Preset::Cbmot);
        cfg.dlt_th = 0.2;
        assert_eq!(coast(&cfg, 1, 1, 0.2), Err(DeathReason::Score));
        assert!(coast(&cfg, 1, 1, 0.20000000000000004).is_ok());
        cfg.lifecycle = Lifecycle::Count;
        assert!(coast(&cfg, 1, 1, 0.0).is_ok());
    }

    #[test]
    fn active_threshold_resets_the_counter() {
        let mut cfg = TrackerConfig::preset(Preset::Cbmot);
        assert_eq!(coast(&cfg, 1, 3, 0.9), Ok((2, 0)));
        cfg.active_th = 0.5;
        assert_eq!(coast(&cfg, 1, 3, 0.9), Ok((2, 4)));
    }

    #[test]
    fn births() {
        let mut cfg = TrackerConfig::preset(Preset::Cbmot);
        cfg.min_hits = 2;
        cfg.det_th = 0.3;
        assert_eq!(birth_active(&cfg, 0.1, true), 2);
        assert_eq!(birth_active(&cfg, 0.3, false), 0);
        assert_eq!(birth_active(&cfg, 0.31, false), 1);
    }
}
