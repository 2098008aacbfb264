//! `hexapodd optimize-gait`: the seed's trajectory optimization (§19,
//! `hexapod_sim::gait_optimization`) with a progress bar, and the optimized profile written as
//! gait settings the generator reads.

use std::path::Path;

use anyhow::{Context, Result};
use hexapod_gait::{GaitConfig, SwingProfile};
use hexapod_kinematics::Robot;
use hexapod_sim::gait_optimization::{self as opt, Report, WalkSpec};
use hexapod_sim::performance::Terms;

/// Settings of one optimization.
pub struct OptimizeOptions<'a> {
    pub robot: &'a Robot,
    pub gait: &'a GaitConfig,
    pub walk: WalkSpec,
    pub max_evals: usize,
    pub progress: bool,
}

/// Run the optimization from the seed's square wave, with a progress bar on the terminal.
pub fn optimize(o: &OptimizeOptions) -> Result<Report> {
    let bar = if o.progress {
        indicatif::ProgressBar::new(o.max_evals as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} evaluations  {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let r = opt::optimize(o.robot, o.gait, &o.walk, o.max_evals, |done, best| {
        bar.set_position(done as u64);
        bar.set_message(format!("best {best:.4}"));
    });
    bar.finish_and_clear();
    Ok(r?)
}

/// The gait settings with the optimized profile, as TOML the generator reads (`--gait FILE`).
pub fn gait_toml(gait: &GaitConfig, r: &Report) -> Result<String> {
    let mut cfg = gait.clone();
    cfg.swing = SwingProfile {
        heights: r.heights_m.clone(),
    };
    let body = toml::to_string(&cfg).context("writing the gait settings")?;
    let mut head = String::from(
        "# Gait settings with the swing profile from `hexapodd optimize-gait` (seed §19).\n",
    );
    let t = r.optimized_weighted.to_array();
    for (name, v) in Terms::NAMES.iter().zip(t) {
        head += &format!("# {name}: {v:.4}\n");
    }
    head += &format!(
        "# total {:.4} (reference {:.4})\n\n",
        r.optimized_weighted.total(),
        r.reference_weighted.total()
    );
    Ok(head + &body)
}

/// `hexapodd optimize-gait`: optimize, print, write the profile.
pub fn run(o: &OptimizeOptions, out: &Path) -> Result<Report> {
    let r = optimize(o)?;
    let text = gait_toml(o.gait, &r)?;
    // The file must read back as the settings it claims to be.
    GaitConfig::parse(&text, &out.display().to_string())?;
    std::fs::write(out, text).with_context(|| format!("{}: cannot write", out.display()))?;
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_written_profile_reads_back_and_walks_as_measured() {
        let robot = Robot::seed();
        let gait = GaitConfig::default_gait();
        let walk = WalkSpec {
            walk_s: 2.0,
            ..WalkSpec::default()
        };
        let o = OptimizeOptions {
            robot: &robot,
            gait: &gait,
            walk,
            max_evals: 40,
            progress: false,
        };
        let r = optimize(&o).unwrap();
        let text = gait_toml(&gait, &r).unwrap();
        let back = GaitConfig::parse(&text, "optimized.toml").unwrap();
        assert_eq!(back.swing.heights, r.heights_m);
        let again = opt::measure(&robot, &back, &back.swing.heights, &walk).unwrap();
        assert_eq!(again, r.optimized);
    }
}
