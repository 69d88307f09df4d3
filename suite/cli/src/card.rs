//! What `train` reports: the loss curves (CSV and PNG), the DAgger round figures and the
//! model card `models/lbplanner.md`, all computed from the run's own records.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use learn::dataset::Counts;
use learn::{Dataset, EpochRecord, Losses};
use plotters::prelude::*;

use crate::train::PipelineConfig;

/// Wall time of one stage of `train`.
#[derive(Debug, Clone)]
pub struct StageTime {
    /// The stage.
    pub name: String,
    /// Its wall time in this invocation [s].
    pub wall_s: f64,
    /// False when the stage's result was read back from a resumed run's files.
    pub ran: bool,
}

impl StageTime {
    /// The stage `name` started at `t`.
    pub fn new(name: &str, t: Instant, ran: bool) -> Self {
        StageTime {
            name: name.to_string(),
            wall_s: t.elapsed().as_secs_f64(),
            ran,
        }
    }
}

/// One DAgger round's figures.
#[derive(Debug, Clone)]
pub struct RoundReport {
    /// Round number, from 1.
    pub round: usize,
    /// Episodes flown.
    pub episodes: usize,
    /// New samples.
    pub samples: usize,
    /// Share of planning iterations at which the expert's path was flown.
    pub take_over_rate: f64,
    /// Mean ground-truth coverage of the novice's episodes.
    pub novice_coverage_mean: f64,
    /// Validation losses and top-1 after the round's retraining.
    pub validation: Option<(Losses, Option<f64>)>,
}

impl RoundReport {
    /// The figures of a round's dataset.
    pub fn of(round: usize, d: &Dataset) -> Self {
        let eps = &d.header.episodes;
        let iterations: usize = eps.iter().map(|e| e.iterations).sum();
        let take_overs: usize = eps.iter().filter_map(|e| e.take_overs).sum();
        RoundReport {
            round,
            episodes: eps.len(),
            samples: d.samples.len(),
            take_over_rate: take_overs as f64 / iterations.max(1) as f64,
            novice_coverage_mean: eps.iter().map(|e| e.coverage_fraction).sum::<f64>()
                / eps.len().max(1) as f64,
            validation: None,
        }
    }
}

/// Appends a Markdown table (header, rule, one line per row) and a blank line to `s`.
fn table(s: &mut String, header: &[&str], rows: impl Iterator<Item = Vec<String>>) {
    let line = |cells: &[String]| format!("| {} |\n", cells.join(" | "));
    s.push_str(&line(
        &header.iter().map(|h| h.to_string()).collect::<Vec<_>>(),
    ));
    s.push_str(&line(&vec!["---".to_string(); header.len()]));
    for row in rows {
        s.push_str(&line(&row));
    }
    s.push('\n');
}

/// A top-1 share with three decimals, or "n/a" without validation samples.
fn fmt_top1(t: Option<f64>) -> String {
    t.map_or_else(|| "n/a".to_string(), |t| format!("{t:.3}"))
}

/// The loss history as CSV (one row per epoch), written atomically.
pub fn write_loss_csv(path: &Path, history: &[EpochRecord]) -> anyhow::Result<()> {
    let mut s = String::from(
        "epoch,train_total,train_scores,train_offsets,train_reconstruction,validation_total,validation_scores,validation_offsets,validation_reconstruction,validation_top1,wall_s\n",
    );
    for h in history {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{}",
            h.epoch,
            h.train.total,
            h.train.scores,
            h.train.offsets,
            h.train.reconstruction,
            h.validation.total,
            h.validation.scores,
            h.validation.offsets,
            h.validation.reconstruction,
            h.validation_top1.map_or(String::new(), |t| t.to_string()),
            h.wall_s
        );
    }
    crate::run::write_atomic(path, s.as_bytes())
}

/// `models/lbplanner.md` → `models/lbplanner-loss.png`.
pub fn loss_png_path(card: &Path) -> PathBuf {
    let stem = card
        .file_stem()
        .map_or("model".into(), |s| s.to_string_lossy().into_owned());
    card.with_file_name(format!("{stem}-loss.png"))
}

/// Loss per head (train and validation) over epochs, one panel per head; a dashed
/// line marks where DAgger rounds start (`supervised_epochs`).
pub fn draw_loss_curves(
    history: &[EpochRecord],
    supervised_epochs: usize,
    out: &Path,
) -> anyhow::Result<()> {
    crate::render::register_font();
    let name = out
        .file_name()
        .map_or("loss.png".into(), |n| n.to_string_lossy().into_owned());
    let tmp = out.with_file_name(format!(".{name}.part.png"));
    {
        let root = BitMapBackend::new(&tmp, (1200, 800)).into_drawing_area();
        root.fill(&WHITE)?;
        let panels = root.split_evenly((2, 2));
        type Pick = fn(&Losses) -> f64;
        let heads: [(&str, Pick); 4] = [
            ("total (weighted)", |l| l.total),
            ("octant scores (MSE)", |l| l.scores),
            ("octant offsets (MSE, rad²)", |l| l.offsets),
            ("reconstruction (MSE)", |l| l.reconstruction),
        ];
        let n = history.len().max(1) as f64;
        for (panel, (title, pick)) in panels.iter().zip(heads) {
            let values: Vec<f64> = history
                .iter()
                .flat_map(|h| [pick(&h.train), pick(&h.validation)])
                .filter(|v| v.is_finite() && *v > 0.0)
                .collect();
            // A linear axis from 0: the curves' drop reads as a share of the loss.
            let lo = 0.0;
            let hi = values.iter().copied().fold(0.0, f64::max).max(1e-9) * 1.15;
            let mut chart = ChartBuilder::on(panel)
                .caption(title, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(64)
                .build_cartesian_2d(0.5..n + 0.5, lo..hi)?;
            chart
                .configure_mesh()
                .x_desc("epoch")
                .y_desc("loss")
                // Whole epochs only.
                .x_labels(history.len().clamp(1, 20))
                .x_label_formatter(&|x| {
                    if (x - x.round()).abs() < 1e-6 {
                        format!("{x:.0}")
                    } else {
                        String::new()
                    }
                })
                .y_label_formatter(&|y| format!("{y:.3}"))
                .label_style(("sans-serif", 13))
                .draw()?;
            let series = |f: fn(&EpochRecord) -> &Losses| -> Vec<(f64, f64)> {
                history
                    .iter()
                    .map(|h| (h.epoch as f64, pick(f(h))))
                    .filter(|(_, v)| v.is_finite() && *v > 0.0)
                    .collect()
            };
            chart
                .draw_series(LineSeries::new(series(|h| &h.train), BLUE.stroke_width(2)))?
                .label("train (mean over the epoch)")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLUE.stroke_width(2)));
            chart
                .draw_series(LineSeries::new(
                    series(|h| &h.validation),
                    RED.stroke_width(2),
                ))?
                .label("validation (after the epoch)")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], RED.stroke_width(2)));
            if supervised_epochs < history.len() {
                let x = supervised_epochs as f64 + 0.5;
                chart
                    .draw_series(DashedLineSeries::new(
                        [(x, lo), (x, hi)],
                        6,
                        4,
                        BLACK.stroke_width(1),
                    ))?
                    .label("DAgger starts")
                    .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLACK));
            }
            chart
                .configure_series_labels()
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .label_font(("sans-serif", 13))
                .draw()?;
        }
        root.present()?;
    }
    std::fs::rename(&tmp, out).with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}

/// Mean angle [deg] between the novice's and the expert's directions over the samples that
/// have both (the DAgger samples), and how many there were.
pub fn mean_direction_angle_deg(d: &Dataset) -> Option<(f64, usize)> {
    let unit =
        |[az, el]: [f64; 2]| glam::DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
    let angles: Vec<f64> = d
        .samples
        .iter()
        .filter_map(|s| Some((s.novice_direction?, s.expert_direction?)))
        .map(|(a, b)| unit(a).dot(unit(b)).clamp(-1.0, 1.0).acos().to_degrees())
        .collect();
    (!angles.is_empty()).then(|| {
        (
            angles.iter().sum::<f64>() / angles.len() as f64,
            angles.len(),
        )
    })
}

/// Everything the model card states.
pub struct Card<'a> {
    /// The command line.
    pub command: String,
    /// The pipeline's config file.
    pub config_file: PathBuf,
    /// The pipeline's config.
    pub config: &'a PipelineConfig,
    /// blake3 of the expert dataset file.
    pub dataset_hash: &'a str,
    /// Counts of the expert dataset.
    pub expert_counts: Counts,
    /// Samples after DAgger aggregation.
    pub total_samples: usize,
    /// Validation samples (unaugmented) and episodes.
    pub validation_samples: usize,
    /// Episodes held out.
    pub validation_episodes: usize,
    /// Epoch records.
    pub history: &'a [EpochRecord],
    /// DAgger rounds.
    pub rounds: &'a [RoundReport],
    /// The exported file's facts.
    pub info: &'a lbplanner::ModelInfo,
    /// blake3 of the exported file.
    pub model_hash: String,
    /// Stage wall times.
    pub stages: &'a [StageTime],
    /// Whole command's wall time [s].
    pub total_wall_s: f64,
    /// The run resumed earlier work.
    pub resumed: bool,
    /// Mean novice/expert direction angle on DAgger samples [deg] and their count.
    pub direction_angle_deg: Option<(f64, usize)>,
    /// The loss curves' PNG.
    pub loss_png: PathBuf,
}

/// The card's line naming the model file and its blake3: written by [`write_card`], read by
/// [`check_model`].
fn model_line(model: &Path, hash: &str) -> String {
    format!("- model file: `{}`, blake3 `{hash}`", model.display())
}

/// The model blake3 a card's text records, if it has the model line.
fn recorded_model_hash(card: &str) -> Option<&str> {
    card.lines().find_map(|l| {
        let (_, rest) = l
            .strip_prefix("- model file: `")?
            .split_once("`, blake3 `")?;
        rest.strip_suffix('`')
    })
}

/// A model with a card beside it (`FILE.md`, as `train` writes it) must be the card's model:
/// a flipped byte in the weights would otherwise fly a different policy without a word.
pub fn check_model(model: &Path, hash: &str) -> Result<(), crate::BadInput> {
    let card = model.with_extension("md");
    let Ok(text) = std::fs::read_to_string(&card) else {
        return Ok(()); // no card: a user's model, known by its hash in the results
    };
    match recorded_model_hash(&text) {
        Some(r) if r != hash => Err(crate::BadInput::msg(format!(
            "{}: blake3 {hash} is not the model its card {} records (blake3 {r}): the file is \
             corrupt or was replaced; re-export it or pass a model without a card",
            model.display(),
            card.display()
        ))),
        _ => Ok(()),
    }
}

/// Writes the model card (Markdown) atomically.
pub fn write_card(c: &Card<'_>) -> anyhow::Result<()> {
    let cfg = c.config;
    let last = c.history.last();
    let mut s = String::new();
    let _ = writeln!(s, "# LBPlanner policy: model card\n");
    let _ = writeln!(
        s,
        "Made by `{}` (config `{}`) at commit `{}`, in {:.0} s wall{}. Every figure below is \
         measured by that run; nothing here is typed in.\n",
        c.command,
        c.config_file.display(),
        env!("TUNNELBENCH_COMMIT"),
        c.total_wall_s,
        if c.resumed {
            " (resumed: stages read back from earlier files show 0 s)"
        } else {
            ""
        }
    );
    let _ = writeln!(s, "{}", model_line(&cfg.model, &c.model_hash));
    let _ = writeln!(
        s,
        "- expert dataset: blake3 `{}`: {} recorded samples ({} after the ±{} column augmentation), {} candidate records, from {} worlds × seeds {:?}",
        c.dataset_hash,
        c.expert_counts.samples,
        c.expert_counts.augmented,
        cfg.labels.max_shift_columns,
        c.expert_counts.candidates,
        cfg.collect.scenarios.len(),
        cfg.collect.seeds
    );
    let _ = writeln!(
        s,
        "- after DAgger: {} samples; validation: {} samples from {} whole episode(s) (no augmented copy of them is trained on)",
        c.total_samples, c.validation_samples, c.validation_episodes
    );
    let _ = writeln!(
        s,
        "- network: {} weights, {} float operations per inference, opset {}; layers in `suite/learn/src/net.rs`; config `{}`",
        c.info.weights,
        c.info.float_operations,
        c.info.opset,
        serde_json::to_string(&cfg.train.net)?
    );
    let _ = writeln!(
        s,
        "- training: Adam, batch {}, learning rate {}, {} supervised epochs + {} DAgger rounds × {} epochs; loss weights alpha {}, beta {}, gamma {}; seed {}",
        cfg.train.batch_size,
        cfg.train.learning_rate,
        cfg.train.epochs,
        cfg.dagger.rounds,
        cfg.dagger.epochs_per_round,
        cfg.train.loss.alpha,
        cfg.train.loss.beta,
        cfg.train.loss.gamma,
        cfg.train.seed
    );
    let _ = writeln!(
        s,
        "- policy: threshold {}, path length {} m; labels: delta_max {} m\n",
        cfg.policy.threshold, cfg.policy.path_length_m, cfg.labels.delta_max_m
    );
    if let Some(h) = last {
        let _ = writeln!(s, "## Validation (after the last epoch)\n");
        let _ = writeln!(s, "| head | MSE |\n|---|---|");
        let _ = writeln!(s, "| octant scores | {:.5} |", h.validation.scores);
        let _ = writeln!(s, "| octant offsets [rad²] | {:.5} |", h.validation.offsets);
        let _ = writeln!(s, "| reconstruction | {:.5} |", h.validation.reconstruction);
        let _ = writeln!(s, "| total (weighted) | {:.5} |\n", h.validation.total);
        let _ = writeln!(
            s,
            "Top-1 octant agreement with the expert on validation data: **{}** (the best predicted octant is one the expert scores best).\n",
            fmt_top1(h.validation_top1)
        );
    }
    match c.direction_angle_deg {
        Some((deg, n)) => {
            let _ = writeln!(
                s,
                "Mean angle between the novice's and the expert's directions on the DAgger samples: **{deg:.1} deg** over {n} samples (the paper: 19 deg on its eval worlds).\n"
            );
        }
        None => {
            let _ = writeln!(s, "No DAgger samples: no novice/expert direction angle.\n");
        }
    }
    let _ = writeln!(s, "## DAgger rounds\n");
    if c.rounds.is_empty() {
        let _ = writeln!(s, "None.\n");
    } else {
        table(
            &mut s,
            &[
                "round",
                "episodes",
                "new samples",
                "expert take-over rate",
                "novice coverage (mean)",
                "validation total",
                "validation top-1",
            ],
            c.rounds.iter().map(|r| {
                let (v, top) = r.validation.map_or((f64::NAN, None), |(l, t)| (l.total, t));
                vec![
                    r.round.to_string(),
                    r.episodes.to_string(),
                    r.samples.to_string(),
                    format!("{:.1}%", 100.0 * r.take_over_rate),
                    format!("{:.3}", r.novice_coverage_mean),
                    format!("{v:.5}"),
                    fmt_top1(top),
                ]
            }),
        );
    }
    let _ = writeln!(
        s,
        "## Epochs\n\n![loss curves]({})\n",
        c.loss_png
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned())
    );
    table(
        &mut s,
        &[
            "epoch",
            "train total",
            "val scores",
            "val offsets",
            "val recon",
            "val top-1",
            "wall [s]",
        ],
        c.history.iter().map(|h| {
            vec![
                h.epoch.to_string(),
                format!("{:.5}", h.train.total),
                format!("{:.5}", h.validation.scores),
                format!("{:.5}", h.validation.offsets),
                format!("{:.5}", h.validation.reconstruction),
                fmt_top1(h.validation_top1),
                format!("{:.0}", h.wall_s),
            ]
        }),
    );
    let _ = writeln!(s, "## Wall time per stage (this invocation)\n");
    table(
        &mut s,
        &["stage", "wall [s]"],
        c.stages.iter().map(|st| {
            let read = if st.ran { "" } else { " (read back)" };
            vec![format!("{}{read}", st.name), format!("{:.0}", st.wall_s)]
        }),
    );
    let machine = crate::provenance();
    let _ = writeln!(
        s,
        "Machine: {} ({}, {} threads, {}), card written {}. Reproduce with `tunnelbench train --config {}` (same commit and seed: same expert dataset hash).",
        machine.host,
        machine.cpu,
        machine.threads,
        machine.os,
        machine.started_utc,
        c.config_file.display()
    );
    crate::run::write_atomic(&cfg.card, s.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_line_reads_back_its_hash() {
        let line = model_line(Path::new("models/lbplanner.onnx"), "ab12");
        let card = format!("# card\n\n{line}\n- expert dataset: blake3 `ffff`: ...\n");
        assert_eq!(recorded_model_hash(&card), Some("ab12"));
        assert_eq!(recorded_model_hash("# a card without the line\n"), None);
    }
}
