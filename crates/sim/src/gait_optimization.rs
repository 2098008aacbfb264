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
use serde::{Deserialize, Serialize};

use crate::performance::{GaitTick, Terms, WalkError, WalkMeasure, measure_walk, smoothness};
use crate::{
    AnyModel, Dynamics, FrictionModel, ModelKind, RapierModel, RapierParams, SimError, SimParams,
    ThesisModel, WorldDraw, WorldRanges,
};

/// Why a profile could not be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OptimizeError {
    #[error("the swing profile: {0}")]
    Profile(#[from] GaitError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Walk(#[from] WalkError),
    #[error("stride: expected a value > 0 m per step, found {0}")]
    Step(f64),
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

/// A floor a candidate gait is measured on: the dynamic model and its feet's friction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Floor {
    pub model: ModelKind,
    /// The thesis model's friction law (rapier's feet are always Coulomb).
    pub friction: FrictionModel,
    /// Coulomb μ of the feet (stick–slip on the thesis model, and rapier).
    pub friction_coefficient: f64,
    /// The scale of the viscous friction c₂ (viscous on the thesis model).
    pub viscous_friction_scale: f64,
}

impl Floor {
    /// The nominal floor of `model`: the seed's viscous friction (thesis) or μ = 0.6 (rapier).
    pub fn nominal(model: ModelKind) -> Floor {
        let w = WorldDraw::nominal(FrictionModel::Viscous);
        Floor {
            model,
            friction: w.friction,
            friction_coefficient: w.friction_coefficient,
            viscous_friction_scale: w.viscous_friction_scale,
        }
    }

    /// The floors a search measures on by default: on `model`, both friction laws (the thesis
    /// model), μ at both ends and the middle of the campaign's range (0.45, 0.6, 0.9) and the
    /// viscous friction ±20 % ([`crate::WorldRanges`]); rapier: μ 0.45, 0.6 and 0.9.
    pub fn defaults(model: ModelKind) -> Vec<Floor> {
        let r = WorldRanges::default();
        let n = Floor::nominal(model);
        let mu = [
            r.friction_coefficient[0],
            n.friction_coefficient,
            r.friction_coefficient[1],
        ];
        let coulomb = mu.map(|m| Floor {
            friction: FrictionModel::StickSlip,
            friction_coefficient: m,
            ..n
        });
        match model {
            ModelKind::Rapier => coulomb.to_vec(),
            ModelKind::Thesis => {
                let s = r.viscous_friction_scale;
                let viscous = [1.0, 1.0 - s, 1.0 + s].map(|v| Floor {
                    viscous_friction_scale: v,
                    ..n
                });
                viscous.into_iter().chain(coulomb).collect()
            }
        }
    }

    /// The plant for this floor, standing at `q0`.
    fn model(
        &self,
        robot: &Robot,
        dt_s: f64,
        q0: hexapod_kinematics::JointAngles,
    ) -> Result<AnyModel, SimError> {
        let mut w = WorldDraw::nominal(self.friction);
        w.friction_coefficient = self.friction_coefficient;
        w.viscous_friction_scale = self.viscous_friction_scale;
        let pose = robot.standing_pose();
        Ok(match self.model {
            ModelKind::Thesis => {
                let mut p = SimParams {
                    dt_s,
                    ..SimParams::default()
                };
                w.apply_thesis(&mut p);
                AnyModel::Thesis(Box::new(ThesisModel::new(robot.clone(), p, pose, q0)?))
            }
            ModelKind::Rapier => {
                // Rapier keeps its own step (its contacts need it); the ball feet stand on the
                // floor.
                let mut p = RapierParams::default();
                w.apply_rapier(&mut p);
                let mut pose = pose;
                pose.position.z += p.foot_radius_m;
                AnyModel::Rapier(Box::new(RapierModel::new(robot.clone(), p, &[], pose, q0)?))
            }
        })
    }
}

/// A gait the search tries: the swing profile's knots, the stride and the cycle period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Candidate {
    /// Swing knots, m above the ground (as `[swing] heights`).
    pub heights_m: Vec<f64>,
    /// Stride, m per step (a tripod walks two strides per cycle).
    pub step_m: f64,
    /// One full cycle of the pattern, s (`period_s`).
    pub period_s: f64,
}

impl Candidate {
    /// Today's gait: `gait`'s swing profile and period at the seed's 0.05 m stride.
    pub fn today(gait: &GaitConfig) -> Candidate {
        Candidate {
            heights_m: gait.swing.heights.clone(),
            step_m: WalkSpec::default().step_m,
            period_s: gait.period_s,
        }
    }

    /// `gait` with this candidate's swing profile and period, validated.
    pub fn gait(&self, gait: &GaitConfig) -> Result<GaitConfig, OptimizeError> {
        let mut cfg = gait.clone();
        cfg.swing = SwingProfile {
            heights: self.heights_m.clone(),
        };
        cfg.period_s = self.period_s;
        cfg.validate("the candidate gait")?;
        if !(self.step_m.is_finite() && self.step_m > 0.0) {
            return Err(OptimizeError::Step(self.step_m));
        }
        Ok(cfg)
    }
}

/// A candidate measured on one floor: the seed's terms over a steady walk and the ground
/// truth's speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FloorMeasure {
    pub floor: Floor,
    pub walk: WalkMeasure,
    /// Distance moved over the measured walk per second, m/s (the ground truth).
    pub speed_m_s: f64,
}

/// Walk `candidate` on `floor`: stand for `w.settle_s`, ramp the stride up from standing at the
/// gait's `max_step_change_m_per_s` (not measured: the mission starts and stops the same way
/// whatever the gait), then measure `w.walk_s` of steady walking (`w.step_m` is not used: the
/// candidate's stride is). Thesis steps are `w.dt_s`; rapier keeps its own.
pub fn measure_on(
    robot: &Robot,
    gait: &GaitConfig,
    candidate: &Candidate,
    w: &WalkSpec,
    floor: &Floor,
) -> Result<FloorMeasure, OptimizeError> {
    let cfg = candidate.gait(gait)?;
    let mut generator = Generator::new(robot, &cfg)?;
    let q0 = generator.output().joints;
    let mut model = floor.model(robot, w.dt_s, q0)?;
    model.run_for(&q0, w.settle_s)?;
    let period = 1.0 / w.control_hz;
    let sub = (period / model.dt_s()).round().max(1.0) as usize;
    let cmd = GaitCommand::forward(candidate.step_m);
    // The ramp, and one cycle more for the feet to reach their steady stride.
    let ramp_s = candidate.step_m / cfg.max_step_change_m_per_s.max(1e-9) + cfg.period_s;
    for _ in 0..(ramp_s / period).ceil() as usize {
        let q = generator.step(&cmd, period)?.joints;
        for _ in 0..sub {
            model.step(&q)?;
        }
    }
    let ticks = (w.walk_s / period).round() as usize;
    let mut m = measure_walk(&mut model, period, ticks, || {
        let g = generator.step(&cmd, period).map_err(|e| e.to_string())?;
        Ok(GaitTick {
            joints: g.joints,
            swinging: g.swinging,
            moved: g.body_moved,
        })
    })?;
    m.terms.smoothness = smoothness(&candidate.heights_m);
    Ok(FloorMeasure {
        floor: *floor,
        walk: m,
        speed_m_s: m.moved_m / (ticks as f64 * period),
    })
}

/// What the search compares candidates by: the seed's performance function per metre walked,
/// normalized by today's gait on each model's nominal floor.
///
/// The seed compared swing profiles at one stride and period, over walks of the same length;
/// once the stride and the period vary, walks of the same duration cover different distances,
/// and most terms (stability, clearance, torques: integrals over time; impact and tangential
/// forces: sums over steps) grow with the time taken. Per metre, a faster gait is charged for
/// what it costs, not for arriving sooner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    /// Today's gait on the nominal floor of each model the floors use.
    pub thesis: Option<ModelReference>,
    pub rapier: Option<ModelReference>,
    pub candidate: Candidate,
}

/// Today's gait on one model's nominal floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelReference {
    /// The weights k (eqs. 19.12–19.18), in [`Terms::NAMES`] order.
    pub weights: [f64; 7],
    /// The weighted total (eq. 19.11) per metre walked.
    pub per_m: f64,
}

impl Reference {
    /// Today's gait (`gait`'s profile and period, the seed's stride) walked on the nominal floor
    /// of each model in `floors`.
    pub fn new(
        robot: &Robot,
        gait: &GaitConfig,
        w: &WalkSpec,
        floors: &[Floor],
    ) -> Result<Reference, OptimizeError> {
        let candidate = Candidate::today(gait);
        let of = |kind: ModelKind| -> Result<Option<ModelReference>, OptimizeError> {
            if !floors.iter().any(|f| f.model == kind) {
                return Ok(None);
            }
            let m = measure_on(robot, gait, &candidate, w, &Floor::nominal(kind))
                .map_err(|e| e.during("today's gait (the reference)"))?;
            let k = Terms::weights_for(&m.walk.terms);
            Ok(Some(ModelReference {
                weights: k.to_array(),
                per_m: m.walk.terms.weighted(&k).total() / m.walk.moved_m,
            }))
        };
        Ok(Reference {
            thesis: of(ModelKind::Thesis)?,
            rapier: of(ModelKind::Rapier)?,
            candidate,
        })
    }

    fn of(&self, kind: ModelKind) -> Option<&ModelReference> {
        match kind {
            ModelKind::Thesis => self.thesis.as_ref(),
            ModelKind::Rapier => self.rapier.as_ref(),
        }
    }
}

/// A candidate measured on every floor.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub candidate: Candidate,
    /// Per floor, in the order given; None where the walk could not be simulated.
    pub floors: Vec<Option<FloorMeasure>>,
    /// Why a floor's walk could not be simulated (the first such).
    pub error: Option<String>,
    /// The mean over floors of the performance per metre, relative to today's gait (1: as
    /// good); infinite where a walk failed or did not move.
    pub cost: f64,
    /// The smallest ZMP margin on any floor, m (−∞ where a walk failed).
    pub zmp_margin_min_m: f64,
    /// The mean and the smallest speed over the floors, m/s.
    pub speed_m_s: f64,
    pub speed_min_m_s: f64,
    /// The stability constraint: the ZMP margin positive throughout every floor's walk.
    pub stable: bool,
}

/// Measure `candidate` on every floor, one after the other (a search runs candidates in
/// parallel). A walk that cannot be simulated makes the candidate infeasible, not an error.
pub fn evaluate(
    robot: &Robot,
    gait: &GaitConfig,
    candidate: &Candidate,
    w: &WalkSpec,
    floors: &[Floor],
    reference: &Reference,
) -> Evaluation {
    let mut error = None;
    let measured: Vec<Option<FloorMeasure>> = floors
        .iter()
        .map(|f| match measure_on(robot, gait, candidate, w, f) {
            Ok(m) => Some(m),
            Err(e) => {
                error.get_or_insert_with(|| e.to_string());
                None
            }
        })
        .collect();
    let mut cost = 0.0;
    let mut margin = f64::INFINITY;
    let (mut speed, mut speed_min) = (0.0, f64::INFINITY);
    for (m, f) in measured.iter().zip(floors) {
        let Some(m) = m else {
            cost = f64::INFINITY;
            margin = f64::NEG_INFINITY;
            speed_min = 0.0;
            continue;
        };
        cost += match reference.of(f.model) {
            Some(r) if m.walk.moved_m > 1e-6 && r.per_m > 0.0 => {
                let k = Terms::from_array(r.weights);
                m.walk.terms.weighted(&k).total() / m.walk.moved_m / r.per_m
            }
            _ => f64::INFINITY,
        };
        margin = margin.min(m.walk.zmp_margin_min_m);
        speed += m.speed_m_s;
        speed_min = speed_min.min(m.speed_m_s);
    }
    let n = floors.len().max(1) as f64;
    Evaluation {
        candidate: candidate.clone(),
        floors: measured,
        error,
        cost: cost / n,
        zmp_margin_min_m: margin,
        speed_m_s: speed / n,
        speed_min_m_s: if floors.is_empty() { 0.0 } else { speed_min },
        stable: margin > 0.0 && margin.is_finite(),
    }
}

/// The box a refinement stays in: each knot's height, the stride and the period, `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    pub knot_m: [f64; 2],
    pub step_m: [f64; 2],
    pub period_s: [f64; 2],
}

impl Bounds {
    fn axis(&self, i: usize, knots: usize) -> [f64; 2] {
        if i < knots {
            self.knot_m
        } else if i == knots {
            self.step_m
        } else {
            self.period_s
        }
    }

    /// The candidate at `x`, each coordinate a fraction of its axis, clamped into the box.
    fn candidate(&self, x: &[f64], knots: usize) -> Candidate {
        let at = |i: usize| {
            let [lo, hi] = self.axis(i, knots);
            lo + x[i].clamp(0.0, 1.0) * (hi - lo)
        };
        Candidate {
            heights_m: (0..knots).map(at).collect(),
            step_m: at(knots),
            period_s: at(knots + 1),
        }
    }

    fn fractions(&self, c: &Candidate) -> Vec<f64> {
        let knots = c.heights_m.len();
        let v = c.heights_m.iter().chain([&c.step_m, &c.period_s]);
        v.enumerate()
            .map(|(i, v)| {
                let [lo, hi] = self.axis(i, knots);
                if hi > lo { (v - lo) / (hi - lo) } else { 0.0 }
            })
            .collect()
    }
}

/// Refine `start` toward the fastest walk that keeps the ZMP margin positive on every floor:
/// Nelder–Mead (as the seed's optimization) in the box `bounds`, scaled to fractions of each
/// axis, minimizing the negated mean speed of a stable candidate, or for an unstable one a cost
/// above any stable one's that grows with how far its margin went below zero. Every evaluation
/// is returned, in order (the caller picks the fastest stable); batches run in parallel
/// (rayon). At most `max_evals` evaluations, more by at most the first simplex's.
#[allow(clippy::too_many_arguments)]
pub fn refine(
    robot: &Robot,
    gait: &GaitConfig,
    start: &Candidate,
    w: &WalkSpec,
    floors: &[Floor],
    reference: &Reference,
    bounds: &Bounds,
    max_evals: usize,
) -> Vec<Evaluation> {
    let knots = start.heights_m.len();
    let score = |e: &Evaluation| {
        if e.stable {
            -e.speed_m_s / 0.1
        } else if e.zmp_margin_min_m.is_finite() {
            1.0 - 100.0 * e.zmp_margin_min_m
        } else {
            1e3
        }
    };
    let mut all: Vec<Evaluation> = Vec::new();
    let nm = NelderMead {
        initial_step: 0.1,
        f_tol: 1e-4,
        x_tol: 1e-3,
        max_evals: max_evals.max(1),
    };
    let speculate = if rayon::current_num_threads() >= 2 {
        2
    } else {
        1
    };
    nm.minimize_batch(
        |xs: &[Vec<f64>], out: &mut Vec<f64>| {
            let evals: Vec<Evaluation> = xs
                .par_iter()
                .map(|x| {
                    evaluate(
                        robot,
                        gait,
                        &bounds.candidate(x, knots),
                        w,
                        floors,
                        reference,
                    )
                })
                .collect();
            out.extend(evals.iter().map(score));
            all.extend(evals);
        },
        &bounds.fractions(start),
        speculate,
    );
    all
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
    fn todays_gait_walks_at_its_strides_per_period_on_every_default_floor() {
        let robot = Robot::seed();
        let gait = GaitConfig::default_gait();
        // The mission's step (at 2 ms the thesis model's contacts are coarse enough to
        // stumble on the stiffer viscous floor).
        let walk = WalkSpec {
            dt_s: 0.0005,
            ..WalkSpec::default()
        };
        let floors = Floor::defaults(ModelKind::Thesis);
        // Both friction laws, μ across the campaign's range, viscous friction ±20 %.
        assert!(floors.iter().any(|f| f.friction == FrictionModel::Viscous));
        assert!(
            floors
                .iter()
                .any(|f| f.friction == FrictionModel::StickSlip)
        );
        let mu: Vec<f64> = floors.iter().map(|f| f.friction_coefficient).collect();
        assert!(mu.contains(&0.45) && mu.contains(&0.9), "{mu:?}");
        let reference = Reference::new(&robot, &gait, &walk, &floors).unwrap();
        assert!(reference.rapier.is_none());
        let today = Candidate::today(&gait);
        let e = evaluate(&robot, &gait, &today, &walk, &floors, &reference);
        assert_eq!(e.error, None);
        // A tripod moves the body one stride per half cycle: 2 × 0.05 m per 1 s.
        let nominal = 2.0 * today.step_m / today.period_s;
        for m in e.floors.iter().flatten() {
            assert!((m.speed_m_s - nominal).abs() < 0.2 * nominal, "{m:?}");
        }
        // Twice the period, half the speed (shorter periods run into the joints' speed limit:
        // at 0.5 s the body makes 0.075 m/s, not 0.2).
        let slow = Candidate {
            period_s: 2.0,
            ..today.clone()
        };
        let s = measure_on(&robot, &gait, &slow, &walk, &floors[0]).unwrap();
        let quick = e.floors[0].unwrap().speed_m_s;
        assert!(
            (s.speed_m_s / quick - 0.5).abs() < 0.05,
            "{} vs {quick}",
            s.speed_m_s
        );
    }

    #[test]
    fn a_candidate_that_cannot_walk_is_infeasible_not_an_error() {
        let robot = Robot::seed();
        let gait = GaitConfig::default_gait();
        let walk = WalkSpec::default();
        let floors = vec![Floor::nominal(ModelKind::Thesis)];
        let reference = Reference::new(&robot, &gait, &walk, &floors).unwrap();
        for bad in [
            Candidate {
                heights_m: vec![0.02, -0.01],
                step_m: 0.05,
                period_s: 1.0,
            },
            Candidate {
                heights_m: vec![0.02],
                step_m: f64::NAN,
                period_s: 1.0,
            },
            Candidate {
                heights_m: vec![0.02],
                step_m: 0.05,
                period_s: 0.0,
            },
        ] {
            let e = evaluate(&robot, &gait, &bad, &walk, &floors, &reference);
            assert!(
                e.error.is_some() && !e.stable && e.cost.is_infinite(),
                "{e:?}"
            );
        }
    }

    #[test]
    fn a_refinement_stays_in_its_box_and_never_returns_less_than_it_walked() {
        let robot = Robot::seed();
        let gait = GaitConfig::default_gait();
        let walk = WalkSpec {
            walk_s: 2.0,
            ..WalkSpec::default()
        };
        let floors = vec![Floor::nominal(ModelKind::Thesis)];
        let reference = Reference::new(&robot, &gait, &walk, &floors).unwrap();
        let bounds = Bounds {
            knot_m: [0.005, 0.05],
            step_m: [0.03, 0.06],
            period_s: [0.8, 1.2],
        };
        let start = Candidate::today(&gait);
        let all = refine(
            &robot, &gait, &start, &walk, &floors, &reference, &bounds, 12,
        );
        // The first simplex (n + 1 = 8 points) and at least one iteration.
        assert!(all.len() >= 9 && all.len() <= 12 + 8, "{}", all.len());
        let first = &all[0].candidate;
        assert!((first.step_m - start.step_m).abs() < 1e-12, "{first:?}");
        assert!((first.period_s - start.period_s).abs() < 1e-12, "{first:?}");
        for e in &all {
            let c = &e.candidate;
            assert!(c.step_m >= 0.03 && c.step_m <= 0.06, "{c:?}");
            assert!(c.period_s >= 0.8 && c.period_s <= 1.2, "{c:?}");
            assert!(
                c.heights_m.iter().all(|h| (0.005..=0.05).contains(h)),
                "{c:?}"
            );
            // Each evaluation is the candidate's own (deterministic) measure.
            let again = evaluate(&robot, &gait, c, &walk, &floors, &reference);
            assert_eq!(again.speed_m_s, e.speed_m_s);
        }
    }

    #[test]
    fn a_profile_below_the_ground_is_an_error_not_a_walk() {
        let robot = Robot::seed();
        let gait = GaitConfig::default_gait();
        let e = measure(&robot, &gait, &[0.02, -0.01], &WalkSpec::default()).unwrap_err();
        assert!(e.to_string().contains("swing"), "{e}");
    }
}
