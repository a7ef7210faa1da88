//! Lifecycle and object death: the active counter, min-hits output rule, max-age and the
//! deletion threshold (spec §7).

use super::config::{OutputRule, TrackerConfig};
use super::trace::DeathReason;
use crate::detections::Class;

/// Active counter of a birth. With no tracklets to match (M = 0) births start at H and ignore
/// det-th (quirk Q2); otherwise a birth is active iff its score is above det-th.
pub fn birth_active(cfg: &TrackerConfig, class: Class, s: f64, no_tracklets: bool) -> u32 {
    if no_tracklets {
        cfg.class_params(class).min_hits
    } else {
        u32::from(s > cfg.det_th)
    }
}

/// Decision for an unmatched tracklet whose score has already been decayed to `c`.
/// `age` is its age before this miss. Returns the new (age, active) or why it dies.
pub fn coast(cfg: &TrackerConfig, class: Class, age: u32, active: u32, c: f64) -> Result<(u32, u32), DeathReason> {
    if cfg.age_kills() && cfg.class_params(class).max_age.is_some_and(|a| age >= a) {
        return Err(DeathReason::MaxAge);
    }
    if cfg.score_kills() && c <= cfg.dlt_th {
        return Err(DeathReason::Score);
    }
    let active = if c > cfg.active_th { active + 1 } else { 0 };
    Ok((age + 1, active))
}

/// Output rule (the class filter is applied by the caller). `active`: written iff active ≥ H.
/// `hits` (AB3DMOT's `output`): written iff hits ≥ H or the scene is in its first H frames
/// (`frames` counts the scene's frames, this one included); a live tracklet is younger than
/// max-age, as AB3DMOT also requires.
pub fn is_output(cfg: &TrackerConfig, class: Class, active: u32, hits: u32, frames: u32) -> bool {
    let h = cfg.class_params(class).min_hits;
    match cfg.output_rule {
        OutputRule::Active => active >= h,
        OutputRule::Hits => hits >= h || frames <= h,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracker::config::{Lifecycle, Preset};

    #[test]
    fn max_age_three_survives_two_misses() {
        let cfg = TrackerConfig::preset(Preset::CountBased);
        let (a1, _) = coast(&cfg, Class::Car, 1, 1, 0.9).unwrap();
        let (a2, _) = coast(&cfg, Class::Car, a1, 0, 0.9).unwrap();
        assert_eq!(coast(&cfg, Class::Car, a2, 0, 0.9), Err(DeathReason::MaxAge));
    }

    #[test]
    fn deletion_threshold_is_strict() {
        let mut cfg = TrackerConfig::preset(Preset::Cbmot);
        cfg.dlt_th = 0.2;
        assert_eq!(coast(&cfg, Class::Car, 1, 1, 0.2), Err(DeathReason::Score));
        assert!(coast(&cfg, Class::Car, 1, 1, 0.20000000000000004).is_ok());
        cfg.lifecycle = Lifecycle::Count;
        assert!(coast(&cfg, Class::Car, 1, 1, 0.0).is_ok());
    }

    #[test]
    fn active_threshold_resets_the_counter() {
        let mut cfg = TrackerConfig::preset(Preset::Cbmot);
        assert_eq!(coast(&cfg, Class::Car, 1, 3, 0.9), Ok((2, 0)));
        cfg.active_th = 0.5;
        assert_eq!(coast(&cfg, Class::Car, 1, 3, 0.9), Ok((2, 4)));
    }

    #[test]
    fn ab3dmots_rule_counts_hits_and_writes_the_first_frames() {
        let cfg = TrackerConfig::preset(Preset::Ab3dmot);
        // Car: min-hits 3. A tracklet with 2 hits is written only in the scene's first 3 frames.
        assert!(is_output(&cfg, Class::Car, 0, 2, 3));
        assert!(!is_output(&cfg, Class::Car, 0, 2, 4));
        assert!(is_output(&cfg, Class::Car, 0, 3, 40));
        // Pedestrian: min-hits 1, every birth is written; max-age 4, car 2.
        assert!(is_output(&cfg, Class::Pedestrian, 0, 1, 40));
        assert!(coast(&cfg, Class::Pedestrian, 3, 0, -0.5).is_ok());
        assert_eq!(coast(&cfg, Class::Car, 2, 0, 5.0), Err(DeathReason::MaxAge));
    }

    #[test]
    fn births() {
        let mut cfg = TrackerConfig::preset(Preset::Cbmot);
        cfg.min_hits = 2;
        cfg.det_th = 0.3;
        assert_eq!(birth_active(&cfg, Class::Car, 0.1, true), 2);
        assert_eq!(birth_active(&cfg, Class::Car, 0.3, false), 0);
        assert_eq!(birth_active(&cfg, Class::Car, 0.31, false), 1);
    }
}
