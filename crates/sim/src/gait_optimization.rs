//! The seed's trajectory optimization (§19), composed: the gait's swing-profile knots tuned by
//! Nelder–Mead (`hexapod_gait::optimize`) to minimize the performance function
//! ([`crate::performance`]) measured on a simulated tripod walk of the thesis model, normalized
//! by a reference walk of the seed's initial guess (a square wave, 2 cm up for the whole swing).
//!
//! `gait` does not depend on `sim`: this is where the two meet, for `hexapodd optimize-gait`,
//! the benchmarks and the Python package alike. Evaluations run in parallel (rayon): the
//! simplex's first points and shrinks as batches, and in each iteration the reflection and
//! expansion together (and both contractions too with four or more threads).

use std::time::Instant;

use hexapod_gait::optimize::{Minimum, NelderMead};
use hexapod_gait::{GaitConfig, GaitError, Generator, SwingProfile};
use hexapod_kinematics::{GaitCommand, Robot};
use rayon::prelude::*;
use serde::Serialize;

use crate::performance::{GaitTick, Terms, WalkError, WalkMeasure, measure_walk, smoothness};
use crate::{Dynamics, SimError, SimParams, ThesisModel};

/// Why a profile could not be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OptimizeError {
    #[error("the swing profile: {0}")]
    Profile(#[from] GaitError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Walk(#[from] WalkError),
    #[error("{what}: {source}")]
    In {
        what: &'static str,
        #[source]
        source: Box<OptimizeError>,
    },
}

impl OptimizeError {
    fn during(self, what: &'static str) -> Self {
        Self::In {
            what,
            source: Box::new(self),
        }
    }
}

/// The walk each evaluation simulates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WalkSpec {
    /// Stride, m per step (0.05: the seed's 0.10 m per tripod cycle).
    pub step_m: f64,
    /// Standing before the walk (not measured), s, and the walk, s.
    pub settle_s: f64,
    pub walk_s: f64,
    /// Simulator step, s (the thesis model), and control rate, Hz.
    pub dt_s: f64,
    pub control_hz: f64,
}

impl Default for WalkSpec {
    fn default() -> Self {
        Self {
            step_m: 0.05,
            settle_s: 0.5,
            walk_s: 4.0,
            dt_s: 0.002,
            control_hz: 50.0,
        }
    }
}

/// Walk the thesis model with the gait's swing profile set to `heights` (m above the ground)
/// and measure the seed's terms (smoothness from the profile itself).
pub fn measure(
    robot: &Robot,
    gait: &GaitConfig,
    heights: &[f64],
    w: &WalkSpec,
) -> Result<WalkMeasure, OptimizeError> {
    let mut cfg = gait.clone();
    cfg.swing = SwingProfile {
        heights: heights.to_vec(),
    };
    cfg.validate("the swing profile")?;
    let mut generator = Generator::new(robot, &cfg)?;
    let q0 = generator.output().joints;
    let params = SimParams {
        dt_s: w.dt_s,
        ..SimParams::default()
    };
    let mut model = ThesisModel::new(robot.clone(), params, robot.standing_pose(), q0)?;
    model.run_for(&q0, w.settle_s)?;
    let period = 1.0 / w.control_hz;
    let cmd = GaitCommand::forward(w.step_m);
    let ticks = (w.walk_s / period).round() as usize;
    let mut m = measure_walk(&mut model, period, ticks, || {
        let g = generator.step(&cmd, period).map_err(|e| e.to_string())?;
        Ok(GaitTick {
            joints: g.joints,
            swinging: g.swinging,
            moved: g.body_moved,
        })
    })?;
    m.terms.smoothness = smoothness(heights);
    Ok(m)
}

/// What an optimization did.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub walk: WalkSpec,
    /// The weights k (eqs. 19.12–19.18) from the reference walk.
    pub weights: Terms,
    pub reference_heights_m: Vec<f64>,
    pub reference: WalkMeasure,
    pub reference_weighted: Terms,
    /// The seed's optimized profile (eq. 19.20) on this walk, for comparison.
    pub seed_heights_m: Vec<f64>,
    pub seed: WalkMeasure,
    pub seed_weighted: Terms,
    pub heights_m: Vec<f64>,
    pub optimized: WalkMeasure,
    pub optimized_weighted: Terms,
    pub evaluations: usize,
    pub iterations: usize,
    pub threads: usize,
    pub wall_time_s: f64,
}

impl std::fmt::Display for Report {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{:<20} {:>10} {:>10} {:>10}",
            "term", "reference", "optimized", "seed §19"
        )?;
        let (a, b, c) = (
            self.reference_weighted.to_array(),
            self.optimized_weighted.to_array(),
            self.seed_weighted.to_array(),
        );
        for (i, name) in Terms::NAMES.iter().enumerate() {
            writeln!(f, "{name:<20} {:>10.4} {:>10.4} {:>10.4}", a[i], b[i], c[i])?;
        }
        writeln!(
            f,
            "{:<20} {:>10.4} {:>10.4} {:>10.4}",
            "total",
            self.reference_weighted.total(),
            self.optimized_weighted.total(),
            self.seed_weighted.total()
        )?;
        let fmt = |h: &[f64]| {
            h.iter()
                .map(|v| format!("{v:.4}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        writeln!(
            f,
            "swing heights [{}] m (from [{}] m); minimum ZMP margin {:.4} m (reference {:.4} m)",
            fmt(&self.heights_m),
            fmt(&self.reference_heights_m),
            self.optimized.zmp_margin_min_m,
            self.reference.zmp_margin_min_m
        )?;
        write!(
            f,
            "{} evaluations ({} iterations) in {:.1} s on {} threads",
            self.evaluations, self.iterations, self.wall_time_s, self.threads
        )
    }
}

/// Run the optimization with as many knots as `gait`'s profile, from the seed's square wave
/// and (with five knots) from the seed's optimized profile, and keep the better result; each
/// descent gets half of `max_evals` (a descent always evaluates its first simplex, so a tiny
/// budget may be exceeded by that). Stability is a constraint on the answer too: when the better
/// descent ends on a profile whose walk tips, the cheapest profile evaluated on the way that
/// walked stably is returned instead (if there was one). `progress(evaluations so far, best
/// cost so far)` is called after every batch (the best of any profile, stable or not, so it
/// can end below the cost of the answer).
pub fn optimize(
    robot: &Robot,
    gait: &GaitConfig,
    walk: &WalkSpec,
    max_evals: usize,
    mut progress: impl FnMut(usize, f64),
) -> Result<Report, OptimizeError> {
    let wall = Instant::now();
    let n = gait.swing.heights.len().max(1);
    let start = SwingProfile::square(n, 0.02).heights;
    let reference = measure(robot, gait, &start, walk)
        .map_err(|e| e.during("the reference walk (square wave)"))?;
    let k = Terms::weights_for(&reference.terms);
    // A profile that cannot walk (under the ground, diverging) is infinitely bad, not an error.
    // With the cost, whether the walk kept the ZMP inside the support throughout.
    let cost = |x: &Vec<f64>| {
        measure(robot, gait, x, walk)
            .map(|m| (m.terms.weighted(&k).total(), m.terms.stability == 0.0))
            .unwrap_or((f64::INFINITY, false))
    };
    // At least one descent runs (a budget of 0 is taken as 1).
    let max_evals = max_evals.max(1);
    let threads = rayon::current_num_threads();
    let speculate = match threads {
        0 | 1 => 1,
        2 | 3 => 2,
        _ => 4,
    };
    let mut nm = NelderMead {
        initial_step: 0.01,
        f_tol: 1e-6,
        x_tol: 1e-5,
        max_evals,
    };
    let mut best = f64::INFINITY;
    // The cheapest profile seen that walked stably: the answer when a descent ends on one that
    // tips (the penalty is a step of the knots, so a simplex can settle just past it).
    let mut best_stable: Option<(Vec<f64>, f64)> = None;
    let mut done = 0;
    let mut iterations = 0;
    // Two starts: the seed's initial guess and the seed's own optimum (where it has as many
    // knots). The cost is rough — the stability penalty is a step function of the knots and a
    // walk's contacts make the rest bumpy — so a simplex can settle in a poor hollow; the better
    // of two descents depends much less on where one of them happened to land.
    let seed = SwingProfile::default().heights;
    let starts: Vec<&Vec<f64>> = if seed.len() == n {
        vec![&start, &seed]
    } else {
        vec![&start]
    };
    let mut m: Option<Minimum> = None;
    for (i, from) in starts.iter().enumerate() {
        // This start's share of the evaluations.
        let budget = done + max_evals.saturating_sub(done) / (starts.len() - i);
        let mut here: Option<Minimum> = None;
        // The step-function cost lets a simplex stall on a ledge; restart from the best point
        // with a fresh simplex while that still improves and evaluations remain.
        while done < budget {
            nm.max_evals = budget - done;
            let x0 = here.as_ref().map_or(*from, |m| &m.x).clone();
            let run = nm.minimize_batch(
                |xs: &[Vec<f64>], out: &mut Vec<f64>| {
                    let costs: Vec<(f64, bool)> = xs.par_iter().map(cost).collect();
                    for (x, &(c, stable)) in xs.iter().zip(&costs) {
                        best = best.min(c);
                        if stable && best_stable.as_ref().is_none_or(|(_, b)| c < *b) {
                            best_stable = Some((x.clone(), c));
                        }
                    }
                    out.extend(costs.iter().map(|(c, _)| c));
                    done += xs.len();
                    progress(done, best);
                },
                &x0,
                speculate,
            );
            iterations += run.iterations;
            if here.as_ref().is_some_and(|prev| run.f >= prev.f - nm.f_tol) {
                break;
            }
            here = Some(run);
        }
        if let Some(h) = here
            && m.as_ref().is_none_or(|b| h.f < b.f)
        {
            m = Some(h);
        }
    }
    let mut m = m.expect("at least one run of the optimizer");
    let mut optimized =
        measure(robot, gait, &m.x, walk).map_err(|e| e.during("the optimized walk"))?;
    if optimized.terms.stability > 0.0
        && let Some((x, _)) = best_stable
    {
        optimized = measure(robot, gait, &x, walk).map_err(|e| e.during("the optimized walk"))?;
        m.x = x;
    }
    let seed_heights = seed;
    let seed =
        measure(robot, gait, &seed_heights, walk).map_err(|e| e.during("the seed's profile"))?;
    Ok(Report {
        walk: *walk,
        weights: k,
        reference_heights_m: start,
        reference_weighted: reference.terms.weighted(&k),
        reference,
        seed_weighted: seed.terms.weighted(&k),
        seed_heights_m: seed_heights,
        seed,
        heights_m: m.x,
        optimized_weighted: optimized.terms.weighted(&k),
        optimized,
        evaluations: done,
        iterations,
        threads,
        wall_time_s: wall.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_optimized_profile_beats_the_reference_and_stays_stable() {
        let robot = Robot::seed();
        let gait = GaitConfig::default_gait();
        let walk = WalkSpec::default();
        let mut calls = 0;
        let r = optimize(&robot, &gait, &walk, 400, |_, _| calls += 1).unwrap();
        assert!(calls > 0 && r.evaluations <= 400 + 4, "{r}");
        // The reference is normalized to 1 per term but stability (its weight is 1: the square
        // wave tips for a moment at each lift-off here).
        let reference = r.reference_weighted.to_array();
        assert_eq!(reference[0], r.reference.terms.stability);
        for v in &reference[1..] {
            assert!((v - 1.0).abs() < 1e-9 || *v == 0.0, "{reference:?}");
        }
        assert!(
            r.optimized_weighted.total() < r.reference_weighted.total() - 0.05,
            "{r}"
        );
        assert_eq!(r.optimized.terms.stability, 0.0, "{r}");
        assert!(r.optimized.zmp_margin_min_m > 0.0, "{r}");
        let again = measure(&robot, &gait, &r.heights_m, &walk).unwrap();
        assert_eq!(again, r.optimized, "the evaluation is deterministic");
    }

    #[test]
    fn a_profile_below_the_ground_is_an_error_not_a_walk() {
        let robot = Robot::seed();
        let gait = GaitConfig::default_gait();
        let e = measure(&robot, &gait, &[0.02, -0.01], &WalkSpec::default()).unwrap_err();
        assert!(e.to_string().contains("swing"), "{e}");
    }
}
