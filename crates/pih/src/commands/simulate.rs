//! `pih simulate`: insertion attempts on the simulated test bed (or on a real cell with
//! `--robot` and `--ft`), their trace, summary and plots.

use std::fmt::Write as _;

use pih_control::ControllerName;
use pih_core::Validate;
use pih_lab::creep::{CreepParams, CreepReport, creep};
use pih_lab::simulate::{SimulateParams, SimulatedAttempt, simulate};

use crate::cli::SimulateArgs;
use crate::error::CliError;
use crate::input::MisalignmentMm;

/// Runs the command; returns the text for standard output.
pub fn run(args: &SimulateArgs) -> Result<String, CliError> {
    // Every input is checked before anything is written.
    let m = MisalignmentMm::parse(&args.misalignment_mm)?;
    if let Some(d) = args.duration_s
        && !(d.is_finite() && d > 0.0 && d <= 3600.0)
    {
        return Err(CliError::usage("--duration-s", d, "in (0, 3600] s"));
    }
    let (config, cell) = crate::input::load_config_and_cell(&args.config)?;
    if args.creep {
        let params = CreepParams {
            config,
            misalignment_mm: [m.x, m.y],
            seed: args.seed,
            duration_s: args.duration_s.unwrap_or(300.0),
        };
        let report = creep(&params, &args.out)?;
        return Ok(creep_lines(&report));
    }
    let config = match args.duration_s {
        Some(d) => {
            let mut c = config.into_inner();
            c.trajectory.duration = d;
            c.check()?
        }
        None => config,
    };
    let cell = crate::input::cell_choice(&cell, &args.cell)?;
    let params = SimulateParams {
        config,
        cell,
        controllers: match args.controller {
            Some(c) => vec![c],
            None => ControllerName::PAPER.to_vec(),
        },
        misalignment_mm: [m.x, m.y],
        seed: args.seed,
    };
    let report = simulate(&params, &args.out)?;
    let mut text = String::new();
    for a in &report.attempts {
        attempt_lines(&mut text, &params, a);
    }
    if let Some([png, svg]) = &report.comparison {
        let _ = writeln!(text, "wrote {}, {}", png.display(), svg.display());
    }
    Ok(text)
}

/// The creep comparison: each controller's force at 10, 30 and 300 s, eq. (2)'s prediction, the
/// bounded variant's bound and peaks, and the files.
fn creep_lines(r: &CreepReport) -> String {
    let mut text = String::new();
    let fmt = |pts: &[(f64, f64)]| {
        pts.iter()
            .map(|(t, f)| format!("{f:.3} N at {t:.0} s"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(text, "nonlinear (eq. 2): {}", fmt(&r.nonlinear.at));
    let _ = writeln!(
        text,
        "  predicted f_sat + ln(1 + K_a K_s v t)/K_a: {}",
        fmt(&r.predicted)
    );
    let _ = writeln!(
        text,
        "  largest 1 s mean {:.3} N, largest reading {:.3} N",
        r.nonlinear.peak_mean_n, r.nonlinear.peak_n
    );
    let _ = writeln!(text, "bounded-nonlinear: {}", fmt(&r.bounded.at));
    let b = &r.bound_terms;
    let _ = writeln!(
        text,
        "  bound f_stop + 7σ + (d+1) K_s v dt = {:.3} + {:.3} + {} × {:.4} = {:.3} N; largest 1 s \
         mean {:.3} N, largest reading {:.3} N",
        b.f_stop_n,
        b.noise_n,
        b.delay + 1,
        b.step_n,
        r.bound_n,
        r.bounded.peak_mean_n,
        r.bounded.peak_n
    );
    match r.nonlinear_passes_bound_s {
        Some(t) => {
            let _ = writeln!(text, "nonlinear's 1 s mean passed the bound at {t:.0} s");
        }
        None => {
            let _ = writeln!(
                text,
                "nonlinear's 1 s mean stayed under the bound in this attempt"
            );
        }
    }
    if let Some(t) = r.bounded_passes_bound_s {
        let _ = writeln!(
            text,
            "bounded-nonlinear's 1 s mean passed its bound at {t:.0} s"
        );
    }
    let files: Vec<String> = r.written.iter().map(|p| p.display().to_string()).collect();
    let _ = writeln!(text, "wrote {}", files.join(", "));
    text
}

/// Two lines per attempt: how it ended and what it wrote.
fn attempt_lines(text: &mut String, params: &SimulateParams, a: &SimulatedAttempt) {
    let o = &a.outcome;
    let mut ended = match o.insertion_time {
        Some(t) => format!("inserted at {t:.3} s"),
        None => format!("not inserted in {:.3} s", o.duration),
    };
    if let Some(e) = o.safety {
        let t = e.k as f64 * params.config.timing.dt;
        let _ = write!(
            ended,
            ", ended by the safety monitor: {} at {t:.3} s ({})",
            e.fault.as_str(),
            e.reaction.as_str()
        );
    }
    let files: Vec<String> = a.written.iter().map(|p| p.display().to_string()).collect();
    // Writing to a String cannot fail.
    let _ = writeln!(
        text,
        "{} ({}): {ended}, peak force {:.2} N, steady fz {:.2} N\n  wrote {}",
        a.controller.as_str(),
        params.caption(),
        o.peak_force,
        o.steady_wrench[2],
        files.join(", ")
    );
    if let Some(stats) = &a.cycle_stats {
        let _ = writeln!(text, "  cycles on the cell: {stats}");
    }
}
