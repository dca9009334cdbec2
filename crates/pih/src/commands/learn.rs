//! `pih train` and `pih importance`: the misalignment models of a collection and their scores
//! (paper V-C, Tables I and II), and the forests' feature importances (V-D, figure 9).

use std::path::Path;

use pih_core::Validate;
use pih_lab::importance;
use pih_lab::train::{self, MODEL_FILE, Metrics, TrainParams};

use crate::cli::{ImportanceArgs, TrainArgs};
use crate::error::CliError;

/// Runs `pih train`.
pub fn run_train(args: &TrainArgs) -> Result<String, CliError> {
    if !(args.test_fraction > 0.0 && args.test_fraction < 1.0) {
        return Err(CliError::usage(
            "--test-fraction",
            args.test_fraction,
            "a fraction in (0, 1), e.g. 0.3",
        ));
    }
    let params = TrainParams {
        features: args.features,
        kernel: args.kernel,
        scaling: args.scaling,
        test_fraction: args.test_fraction,
        folds: args.folds,
        seed: args.seed,
        restarts: args.restarts.unwrap_or(match args.kernel {
            train::KernelChoice::Auto => train::AUTO_RESTARTS,
            _ => train::FIXED_RESTARTS,
        }),
        max_rows: args.max_rows as usize,
    }
    .check()?;
    let prior = args
        .prior_model
        .as_deref()
        .map(train::Prior::read)
        .transpose()?;
    let trained = train::train_with(&args.data, &params, prior.as_ref())?;
    train::write(&args.out, &trained)?;
    Ok(summary(&trained.metrics, &args.out))
}

/// Runs `pih importance`.
pub fn run_importance(args: &ImportanceArgs) -> Result<String, CliError> {
    let report =
        importance::importances(&args.data, args.features, args.trees as usize, args.seed)?;
    let written = importance::write(
        &args.out,
        &report,
        "Feature importance (fig:feature_analysis)",
    )?;
    let mut text = String::new();
    for f in &report.features {
        text.push_str(&format!(
            "{:6} x {:.3} ± {:.3}   y {:.3} ± {:.3}\n",
            f.feature, f.x_mean, f.x_std, f.y_mean, f.y_std
        ));
    }
    for p in written {
        text.push_str(&format!("wrote {}\n", p.display()));
    }
    Ok(text)
}

fn summary(m: &Metrics, out: &Path) -> String {
    let s = &m.scores;
    let rows = &m.rows;
    let subsample = m.subsample.map_or(String::new(), |s| {
        format!(
            "subsampled {} of the {} usable rows (seed {}, --max-rows)\n",
            s.to, s.from, s.seed
        )
    });
    // Each model's kernel shape and scaling (what `--kernel auto` chose, or what was asked).
    let chosen = ["classifier x", "classifier y", "regressor x", "regressor y"]
        .iter()
        .zip(&m.hyper_parameters)
        .map(|(name, h)| {
            let kernel = if h.kernel.length_scales().len() > 1 {
                "ard"
            } else {
                "isotropic"
            };
            format!("{name} {kernel}/{:?}", h.scaling).to_lowercase()
        })
        .collect::<Vec<_>>()
        .join(", ");
    let c = &m.calibration;
    let cover = |a: usize| {
        c.coverage[a]
            .iter()
            .map(|v| format!("{:.2}", v.observed))
            .collect::<Vec<_>>()
            .join("/")
    };
    let prior = m.prior.as_ref().map_or(String::new(), |p| {
        format!(
            "adapted from {} ({} rows); the prior alone: accuracy x {:.3}, y {:.3}; rmse x {:.3} mm, y {:.3} mm\n",
            p.model, p.n_train, p.scores.accuracy_x, p.scores.accuracy_y, p.scores.rmse_x_mm, p.scores.rmse_y_mm
        )
    });
    format!(
        "{} rows: {} used, {} inserted and {} unconverged left out ({} incomplete)\n\
         {subsample}{prior}{} split: {} train, {} test\n\
         models: {chosen}\n\
         accuracy x {:.3}, y {:.3}; rmse x {:.3} mm, y {:.3} mm; direction accuracy x {:.3}, y {:.3}\n\
         50/90/95 % intervals hold x {}, y {}; classifier ECE x {:.3}, y {:.3}\n\
         fit {:.1} s; wrote {}\n",
        rows.rows,
        rows.used,
        rows.excluded_inserted,
        rows.excluded_unconverged,
        rows.excluded_incomplete,
        m.split.kind,
        m.split.n_train,
        m.split.n_test,
        s.accuracy_x,
        s.accuracy_y,
        s.rmse_x_mm,
        s.rmse_y_mm,
        s.direction_accuracy_x,
        s.direction_accuracy_y,
        cover(0),
        cover(1),
        c.reliability[0].ece,
        c.reliability[1].ece,
        m.fit_time_s,
        out.join(MODEL_FILE).display(),
    )
}
