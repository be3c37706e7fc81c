//! The peripheral detection task (after ISO 17488, the detection response task): small
//! stimuli shown at random intervals at the eccentricities the experiment gives, left or
//! right of the centre of the screen on its horizontal meridian, each answered by a key or a
//! button. Their times and places come from the run's seed, so the browser that shows them
//! and the server that scores a run agree on them; the answers are kept with the run.

use super::file::Detection;
use crate::random::{seeded, uniform};
use crate::tick::{TICK_HZ, Tick};
use serde::{Deserialize, Serialize};

/// Most stimuli one run may have (an hour at one every 3 s).
pub const MAX_STIMULI: usize = 1200;

/// One stimulus.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stimulus {
    /// Shown from this tick...
    pub onset: Tick,
    /// ... until this one (or until answered).
    pub until: Tick,
    /// Degrees of visual angle from the centre of the screen, and which side (true: left).
    pub eccentricity_deg: f32,
    pub left: bool,
}

/// The stimuli of a run from tick `from` to tick `to`, drawn from `seed`.
pub fn schedule(spec: &Detection, seed: u64, from: Tick, to: Tick) -> Vec<Stimulus> {
    let mut rng = seeded(seed ^ 0xd7_0000_0000);
    let ticks = |s: f64| (s * TICK_HZ as f64).round() as Tick;
    let [lo, hi] = spec.interval_s;
    let mut out = Vec::new();
    let mut at = from;
    while out.len() < MAX_STIMULI {
        at += ticks(lo as f64 + uniform(&mut rng) * (hi - lo) as f64).max(1);
        if at >= to {
            break;
        }
        let k = (uniform(&mut rng) * spec.eccentricities_deg.len() as f64) as usize;
        let eccentricity_deg = spec.eccentricities_deg[k.min(spec.eccentricities_deg.len() - 1)];
        let left = uniform(&mut rng) < 0.5;
        out.push(Stimulus {
            onset: at,
            until: at + ticks(spec.shown_s as f64),
            eccentricity_deg,
            left,
        });
    }
    out
}

/// How the task went.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct DetectionMeasures {
    pub drt_stimuli: u32,
    pub drt_hits: u32,
    pub drt_misses: u32,
    /// Hits over stimuli.
    pub drt_hit_rate: Option<f64>,
    /// Response time of the hits, mean and sample standard deviation, s.
    pub drt_mean_rt_s: Option<f64>,
    pub drt_sd_rt_s: Option<f64>,
    /// Answers that answered nothing: too soon after an onset, too late, or a second one.
    pub drt_false_alarms: u32,
}

/// Each stimulus's response time (s), None for a miss, and the measures: an answer counts
/// for the last stimulus shown before it when it comes `too_soon_s` to `answer_s` after its
/// onset and is its first.
pub fn score(
    spec: &Detection,
    stimuli: &[Stimulus],
    answers: &[Tick],
) -> (Vec<Option<f64>>, DetectionMeasures) {
    let mut rts: Vec<Option<f64>> = vec![None; stimuli.len()];
    let mut m = DetectionMeasures {
        drt_stimuli: stimuli.len() as u32,
        ..DetectionMeasures::default()
    };
    for &a in answers {
        let k = stimuli.partition_point(|s| s.onset <= a);
        let hit = k.checked_sub(1).filter(|&k| {
            let rt = (a - stimuli[k].onset) as f64 / TICK_HZ as f64;
            rts[k].is_none() && rt >= spec.too_soon_s as f64 && rt <= spec.answer_s as f64
        });
        match hit {
            Some(k) => rts[k] = Some((a - stimuli[k].onset) as f64 / TICK_HZ as f64),
            None => m.drt_false_alarms += 1,
        }
    }
    let hits: Vec<f64> = rts.iter().flatten().copied().collect();
    m.drt_hits = hits.len() as u32;
    m.drt_misses = m.drt_stimuli - m.drt_hits;
    if !stimuli.is_empty() {
        m.drt_hit_rate = Some(m.drt_hits as f64 / m.drt_stimuli as f64);
    }
    if !hits.is_empty() {
        let mean = hits.iter().sum::<f64>() / hits.len() as f64;
        m.drt_mean_rt_s = Some(mean);
        if hits.len() > 1 {
            let var =
                hits.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (hits.len() - 1) as f64;
            m.drt_sd_rt_s = Some(var.sqrt());
        }
    }
    (rts, m)
}

/// The horizontal half-width of the picture, degrees of visual angle, for a screen
/// `width_cm` wide seen from `distance_cm`: the farthest a stimulus may be shown.
pub fn half_field_deg(width_cm: f32, distance_cm: f32) -> f32 {
    libm::atanf(width_cm / 2.0 / distance_cm.max(1.0)).to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> Detection {
        Detection {
            eccentricities_deg: vec![10.0, 20.0],
            interval_s: [3.0, 5.0],
            shown_s: 1.0,
            answer_s: 2.5,
            too_soon_s: 0.1,
        }
    }

    #[test]
    fn stimuli_come_every_3_to_5_s_at_the_eccentricities_asked_and_the_seed_fixes_them() {
        let s = schedule(&spec(), 1, 0, 600 * 120);
        let gaps: Vec<Tick> = s.windows(2).map(|w| w[1].onset - w[0].onset).collect();
        assert!(gaps.iter().all(|&g| (360..=600).contains(&g)), "{gaps:?}");
        // Ten minutes at 4 s on average: about 150.
        assert!((130..=170).contains(&s.len()), "{}", s.len());
        assert!(s.iter().all(|x| [10.0, 20.0].contains(&x.eccentricity_deg)));
        let left = s.iter().filter(|x| x.left).count();
        assert!(
            left > s.len() / 3 && left < 2 * s.len() / 3,
            "{left} of {}",
            s.len()
        );
        assert_eq!(s, schedule(&spec(), 1, 0, 600 * 120));
        assert_ne!(s, schedule(&spec(), 2, 0, 600 * 120));
    }

    #[test]
    fn answers_in_the_window_are_hits_and_the_rest_false_alarms() {
        let stimuli = schedule(&spec(), 3, 0, 60 * 120);
        let on = |k: usize| stimuli[k].onset;
        // 0.5 s after the first; 0.05 s after the second (too soon) and again at 0.6 s; the
        // third unanswered; 3 s after the fourth (too late).
        let answers = [on(0) + 60, on(1) + 6, on(1) + 72, on(3) + 360];
        let (rts, m) = score(&spec(), &stimuli, &answers);
        assert_eq!(rts[0], Some(0.5));
        assert_eq!(rts[1], Some(0.6));
        assert_eq!(rts[2], None);
        assert_eq!(rts[3], None);
        assert_eq!(m.drt_hits, 2);
        assert_eq!(m.drt_false_alarms, 2);
        assert_eq!(m.drt_misses, m.drt_stimuli - 2);
        assert!((m.drt_mean_rt_s.unwrap() - 0.55).abs() < 1e-9);
    }

    #[test]
    fn a_53_cm_screen_at_65_cm_spans_22_degrees_each_side() {
        assert!((half_field_deg(53.0, 65.0) - 22.18).abs() < 0.01);
    }
}
