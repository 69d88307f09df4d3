//! The report's figures, each written as PNG and SVG: Fig. 4 (LB vs shadow GB direction),
//! Fig. 5 (trajectories over each world), Fig. 8 (explored volume over time), cost growth.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use plotters::coord::Shift;
use plotters::prelude::*;
use sim::EpisodeResult;

use super::{PaperTable, Runs};
use crate::run::write_atomic;

/// What was drawn, for the text.
#[derive(Debug, Default)]
pub struct Drawn {
    /// Files written (PNG and SVG).
    pub files: Vec<PathBuf>,
    /// Fig. 4 over the worlds the paper gives its mean for (T and square) [deg].
    pub fig4_paper_worlds_deg: Option<f64>,
    /// Fig. 4 per world: (world, mean [deg], iterations).
    pub fig4: Vec<(String, f64, usize)>,
    /// Fig. 5 per world: the PNG's file name, or why it is missing.
    pub fig5: Vec<(String, Result<String, String>)>,
    /// Cost growth fits: (world, planner, slope [ms per 1000 m³], intercept [ms], points).
    pub slopes: Vec<(String, String, f64, f64, usize)>,
    /// Median t_c [ms] over the first and the last third of each (world, planner)'s
    /// iterations in mission order (robust to the heavy first call).
    pub thirds: Vec<(String, String, f64, f64)>,
    /// Fig. 8 was drawn.
    pub fig8: bool,
}

impl Drawn {
    /// The figure sections of `REPRODUCTION.md`.
    pub fn markdown(&self, s: &mut String, paper: &PaperTable) {
        let _ = writeln!(s, "\n## Fig. 4: direction of LB against the shadow GB\n");
        if self.fig4.is_empty() {
            let _ = writeln!(s, "No LB run with a GB shadow in these results.");
        } else {
            let theirs = paper
                .other_figures
                .get("lb_gb_mean_abs_direction_difference_deg")
                .map_or(String::new(), |t| {
                    format!(" (the paper: {t:.0}° on T and square)")
                });
            let _ = writeln!(
                s,
                "![Fig. 4](fig4-direction-angle.png)\n\nAngle between the body-frame \
                 directions of LB's path and of the path the shadow GB proposed at the same \
                 iteration, 2 m along each{theirs}:\n"
            );
            let _ = writeln!(
                s,
                "| world | iterations | mean angle [deg] |\n|---|---|---|"
            );
            for (w, mean, n) in &self.fig4 {
                let _ = writeln!(s, "| {w} | {n} | {mean:.1} |");
            }
        }
        let _ = writeln!(s, "\n## Fig. 5: trajectories over each world\n");
        for (w, f) in &self.fig5 {
            match f {
                Ok(file) => {
                    let _ = writeln!(s, "![{w}]({file})\n");
                }
                Err(why) => {
                    let _ = writeln!(s, "- {w}: not drawn: {why}");
                }
            }
        }
        let _ = writeln!(s, "\n## Fig. 8: explored volume over mission time\n");
        if self.fig8 {
            let _ = writeln!(
                s,
                "![Fig. 8](fig8-explored-volume.png)\n\nOne line per run (ground-truth \
                 coverage, mission time with the compute charge)."
            );
        }
        let _ = writeln!(
            s,
            "\n## Cost growth: iteration time against explored volume\n"
        );
        let _ = writeln!(
            s,
            "![cost growth](cost-growth.png)\n\nThe paper says in words that GB's cost grows \
             with the map while LB's stays flat. Least-squares line t_c = a + b V per world \
             and planner, V the explored volume at the iteration:\n"
        );
        let _ = writeln!(
            s,
            "| world | planner | iterations | a [ms] | b [ms per 1000 m³] | median t_c, first third [ms] | last third [ms] |\n|---|---|---|---|---|---|---|"
        );
        for (w, p, b, a, n) in &self.slopes {
            let (first, last) = self
                .thirds
                .iter()
                .find(|t| &t.0 == w && &t.1 == p)
                .map_or(("–".into(), "–".into()), |t| {
                    (format!("{:.2}", t.2), format!("{:.2}", t.3))
                });
            let _ = writeln!(
                s,
                "| {w} | {p} | {n} | {a:.2} | {b:.3} | {first} | {last} |"
            );
        }
        let _ = writeln!(
            s,
            "\nThe line is fitted to every iteration, so a planner's heavy first call (GB builds \
             its first graph on an empty map) weighs on it; the medians by thirds of the \
             mission are the robust reading. The y axis is logarithmic, so a straight fit \
             shows as a curve."
        );
    }
}

/// A planner's colour in every figure.
pub fn colour(planner: &str) -> RGBColor {
    match planner {
        "lb" => RGBColor(230, 97, 1),
        "gb" => RGBColor(40, 90, 200),
        "gap" => RGBColor(0, 150, 70),
        _ => RGBColor(90, 90, 90),
    }
}

/// A figure drawable on any plotters backend.
pub trait Figure {
    /// Panels side by side (one per world).
    fn panels(&self) -> usize;
    fn size(&self) -> (u32, u32) {
        panels_size(self.panels())
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static;
}

/// Writes `fig` as `stem.png` and `stem.svg` in `out` (each atomically) and notes both in
/// `drawn`.
fn save(fig: &impl Figure, out: &Path, stem: &str, drawn: &mut Drawn) -> anyhow::Result<()> {
    drawn.files.extend(save_files(fig, out, stem)?);
    Ok(())
}

/// Writes `fig` as `stem.png` and `stem.svg` in `out` (each atomically); the two files.
pub fn save_files(fig: &impl Figure, out: &Path, stem: &str) -> anyhow::Result<[PathBuf; 2]> {
    crate::render::register_font();
    let png = out.join(format!("{stem}.png"));
    let tmp = out.join(format!(".{stem}.part.png"));
    {
        let root = BitMapBackend::new(&tmp, fig.size()).into_drawing_area();
        root.fill(&WHITE)?;
        fig.draw(&root)
            .with_context(|| format!("drawing {}", png.display()))?;
        root.present()?;
    }
    std::fs::rename(&tmp, &png).with_context(|| format!("writing {}", png.display()))?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, fig.size()).into_drawing_area();
        root.fill(&WHITE)?;
        fig.draw(&root)?;
        root.present()?;
    }
    let svg_file = out.join(format!("{stem}.svg"));
    write_atomic(&svg_file, svg.as_bytes())?;
    Ok([png, svg_file])
}

/// Draws every figure the results support into `out`.
pub fn draw_all(runs: &Runs, dir: &Path, out: &Path) -> anyhow::Result<Drawn> {
    let mut drawn = Drawn::default();
    let worlds: Vec<&str> = runs
        .manifest
        .worlds
        .iter()
        .map(|w| w.name.as_str())
        .collect();
    // Fig. 4.
    let mut panels = Vec::new();
    let mut all = Vec::new();
    for w in &worlds {
        let angles: Vec<f64> = runs.of(w, "lb").flat_map(direction_angles_deg).collect();
        if !angles.is_empty() {
            let mean = angles.iter().sum::<f64>() / angles.len() as f64;
            drawn.fig4.push((w.to_string(), mean, angles.len()));
            if matches!(*w, "t-junction" | "square-circuit") {
                all.extend_from_slice(&angles);
            }
            panels.push((w.to_string(), angles));
        }
    }
    if !panels.is_empty() {
        drawn.fig4_paper_worlds_deg =
            (!all.is_empty()).then(|| all.iter().sum::<f64>() / all.len() as f64);
        save(
            &Histograms { panels },
            out,
            "fig4-direction-angle",
            &mut drawn,
        )?;
    }
    // Fig. 5.
    for w in &runs.manifest.worlds {
        let rs: Vec<&EpisodeResult> = runs
            .results
            .iter()
            .filter(|r| r.scenario.name == w.name)
            .collect();
        let stem = format!("fig5-{}", w.name);
        let file = resolve(&w.file, dir);
        let r = crate::render::render_results(&file, &rs, out, &stem)
            .map(|files| {
                drawn.files.extend(files);
                format!("{stem}.png")
            })
            .map_err(|e| format!("{e:#}"));
        drawn.fig5.push((w.name.clone(), r));
    }
    // Fig. 8 and cost growth.
    let mut figure = PerWorld {
        worlds: worlds.iter().map(|w| w.to_string()).collect(),
        runs: &runs.results,
        kind: Panels::Volume,
    };
    save(&figure, out, "fig8-explored-volume", &mut drawn)?;
    drawn.fig8 = true;
    let mut fits = Vec::new();
    for w in &worlds {
        for p in &runs.manifest.planners {
            let pts = cost_points(runs.of(w, &p.name));
            let mut ts: Vec<(f64, f64)> = runs
                .of(w, &p.name)
                .flat_map(|r| {
                    r.iterations
                        .iter()
                        .map(|it| (it.mission_time_s, 1e3 * it.compute_time_s))
                })
                .collect();
            ts.sort_by(|a, b| a.0.total_cmp(&b.0));
            if ts.len() >= 3 {
                let third = ts.len() / 3;
                let median = |v: &[(f64, f64)]| {
                    let mut t: Vec<f64> = v.iter().map(|x| x.1).collect();
                    t.sort_by(f64::total_cmp);
                    t[t.len() / 2]
                };
                drawn.thirds.push((
                    w.to_string(),
                    p.name.clone(),
                    median(&ts[..third]),
                    median(&ts[ts.len() - third..]),
                ));
            }
            if let Some((a, b)) = fit(&pts) {
                drawn
                    .slopes
                    .push((w.to_string(), p.name.clone(), 1e3 * b, a, pts.len()));
                fits.push((w.to_string(), p.name.clone(), a, b));
            }
        }
    }
    figure.kind = Panels::Cost(fits);
    save(&figure, out, "cost-growth", &mut drawn)?;
    Ok(drawn)
}

/// The scenario file of a manifest entry: as written (relative to the working directory),
/// else relative to the results folder's repository.
fn resolve(file: &str, dir: &Path) -> PathBuf {
    let p = PathBuf::from(file);
    if p.is_file() || p.is_absolute() {
        return p;
    }
    dir.ancestors()
        .map(|a| a.join(file))
        .find(|c| c.is_file())
        .unwrap_or(p)
}

/// Angles [deg] between a run's direction and its shadow's, at every iteration with both.
pub fn direction_angles_deg(r: &EpisodeResult) -> Vec<f64> {
    let unit = |[az, el]: [f64; 2]| {
        let (se, ce) = el.sin_cos();
        let (sa, ca) = az.sin_cos();
        [ce * ca, ce * sa, se]
    };
    r.iterations
        .iter()
        .filter_map(|it| {
            let a = unit(it.direction_rad?);
            let b = unit(it.shadow.as_ref()?.direction_rad?);
            let dot = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).clamp(-1.0, 1.0);
            Some(dot.acos().to_degrees())
        })
        .collect()
}

/// (explored volume [m³], t_c [ms]) at every iteration of the runs.
fn cost_points<'a>(runs: impl Iterator<Item = &'a EpisodeResult>) -> Vec<(f64, f64)> {
    runs.flat_map(|r| {
        r.iterations
            .iter()
            .map(|it| (it.explored_volume_m3, 1e3 * it.compute_time_s))
    })
    .collect()
}

/// Least-squares line y = a + b x (none for fewer than 3 points or no spread in x).
pub fn fit(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| {
        let b = sxy / sxx;
        (my - b * mx, b)
    })
}

struct Histograms {
    panels: Vec<(String, Vec<f64>)>,
}

impl Figure for Histograms {
    fn panels(&self) -> usize {
        self.panels.len()
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        const BIN_DEG: f64 = 10.0;
        let areas = root.split_evenly((1, self.panels.len().max(1)));
        for (area, (world, angles)) in areas.iter().zip(&self.panels) {
            let mut counts = [0usize; 18];
            for a in angles {
                counts[((a / BIN_DEG) as usize).min(17)] += 1;
            }
            let n = angles.len().max(1) as f64;
            let top = counts.iter().copied().max().unwrap_or(1) as f64 / n;
            let mean = angles.iter().sum::<f64>() / n;
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{world}: mean {mean:.1}° (n = {})", angles.len()),
                    ("sans-serif", 16),
                )
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(50)
                .build_cartesian_2d(0.0..180.0, 0.0..(top * 1.15).max(0.05))?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_desc("angle LB vs shadow GB [deg]")
                .y_desc("share of iterations")
                .label_style(("sans-serif", 12))
                .draw()?;
            chart.draw_series(counts.iter().enumerate().map(|(i, c)| {
                let x0 = i as f64 * BIN_DEG;
                Rectangle::new(
                    [(x0 + 0.5, 0.0), (x0 + BIN_DEG - 0.5, *c as f64 / n)],
                    colour("lb").mix(0.8).filled(),
                )
            }))?;
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(mean, 0.0), (mean, top * 1.1)],
                BLACK.stroke_width(2),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                format!(" mean {mean:.1}°"),
                (mean, top * 1.1),
                ("sans-serif", 13),
            )))?;
        }
        Ok(())
    }
}

/// One panel per world side by side, each drawn by `panel` with that world's runs.
fn world_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    worlds: &[String],
    runs: &[EpisodeResult],
    mut panel: impl FnMut(&DrawingArea<DB, Shift>, &str, &[&EpisodeResult]) -> anyhow::Result<()>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let areas = root.split_evenly((1, worlds.len().max(1)));
    for (area, world) in areas.iter().zip(worlds) {
        let rs: Vec<&EpisodeResult> = runs.iter().filter(|r| &r.scenario.name == world).collect();
        panel(area, world, &rs)?;
    }
    Ok(())
}

/// Pixels of `n` world panels side by side.
fn panels_size(n: usize) -> (u32, u32) {
    (460 * n.max(1) as u32, 400)
}

/// Legend entries: one per planner present, in first-seen order.
fn planners_of<'a>(runs: impl Iterator<Item = &'a EpisodeResult>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in runs {
        if !out.contains(&r.planner) {
            out.push(r.planner.clone());
        }
    }
    out
}

/// A figure of one panel per world over the runs.
struct PerWorld<'a> {
    worlds: Vec<String>,
    runs: &'a [EpisodeResult],
    kind: Panels,
}

/// What each world's panel shows.
enum Panels {
    /// Explored volume over mission time, a line per run (Fig. 8).
    Volume,
    /// t_c against explored volume with the fitted lines: (world, planner, a [ms], b [ms per m³]).
    Cost(Vec<(String, String, f64, f64)>),
}

impl Figure for PerWorld<'_> {
    fn panels(&self) -> usize {
        self.worlds.len()
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        world_panels(
            root,
            &self.worlds,
            self.runs,
            |area, world, rs| match &self.kind {
                Panels::Volume => volume_panel(area, world, rs),
                Panels::Cost(fits) => cost_panel(area, world, rs, fits),
            },
        )
    }
}

fn volume_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    world: &str,
    rs: &[&EpisodeResult],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let t_max = rs.iter().map(|r| r.mission_time_s).fold(1.0, f64::max);
    let v_max = rs.iter().map(|r| r.explored_volume_m3).fold(1.0, f64::max);
    let mut chart = ChartBuilder::on(area)
        .caption(world, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max * 1.02, 0.0..v_max * 1.05)?;
    chart
        .configure_mesh()
        .x_desc("mission time [s]")
        .y_desc("explored volume [m³]")
        .label_style(("sans-serif", 12))
        .draw()?;
    for planner in planners_of(rs.iter().copied()) {
        let c = colour(&planner);
        let mut first = true;
        for r in rs.iter().filter(|r| r.planner == planner) {
            let line = r
                .volume_series
                .iter()
                .map(|v| (v.mission_time_s, v.explored_volume_m3));
            let series = chart.draw_series(LineSeries::new(line, c.stroke_width(2)))?;
            if first {
                series.label(planner.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3))
                });
                first = false;
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
}

fn cost_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    world: &str,
    rs: &[&EpisodeResult],
    fits: &[(String, String, f64, f64)],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let pts = cost_points(rs.iter().copied());
    let v_max = pts.iter().map(|p| p.0).fold(1.0, f64::max);
    let t_max = pts.iter().map(|p| p.1).fold(1.0, f64::max);
    let t_min = pts
        .iter()
        .map(|p| p.1)
        .filter(|t| *t > 0.0)
        .fold(t_max, f64::min);
    let mut chart = ChartBuilder::on(area)
        .caption(format!("{world}: t_c per iteration"), ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..v_max * 1.02, (t_min * 0.8..t_max * 1.25).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("explored volume at the iteration [m³]")
        .y_desc("t_c [ms] (log)")
        .label_style(("sans-serif", 12))
        .draw()?;
    for planner in planners_of(rs.iter().copied()) {
        let c = colour(&planner);
        let p = cost_points(rs.iter().copied().filter(|r| r.planner == planner));
        chart
            .draw_series(
                p.iter()
                    .filter(|(_, t)| *t > 0.0)
                    .map(|&(v, t)| Circle::new((v, t), 2, c.mix(0.5).filled())),
            )?
            .label(planner.clone())
            .legend(move |(x, y)| Circle::new((x + 9, y), 4, c.filled()));
        if let Some((_, _, a, b)) = fits.iter().find(|f| f.0 == world && f.1 == planner) {
            // The fit over the planner's own volume range, where it is positive.
            let lo = p.iter().map(|q| q.0).fold(f64::INFINITY, f64::min);
            let hi = p.iter().map(|q| q.0).fold(0.0, f64::max);
            let line: Vec<(f64, f64)> = (0..=50)
                .map(|i| lo + (hi - lo) * f64::from(i) / 50.0)
                .map(|v| (v, a + b * v))
                .filter(|(_, t)| *t >= t_min * 0.8)
                .collect();
            chart.draw_series(LineSeries::new(line, c.stroke_width(2)))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_is_fitted_exactly() {
        let pts: Vec<(f64, f64)> = (0..10)
            .map(|i| (f64::from(i), 2.0 + 0.5 * f64::from(i)))
            .collect();
        let (a, b) = fit(&pts).unwrap();
        assert!((a - 2.0).abs() < 1e-12 && (b - 0.5).abs() < 1e-12);
        assert!(fit(&pts[..2]).is_none());
        assert!(fit(&[(1.0, 1.0), (1.0, 2.0), (1.0, 3.0)]).is_none());
    }
}
