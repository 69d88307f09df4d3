//! `tunnelbench render`: a top view (floor height as colour) and a side view of a world's
//! interior on the coverage grid, with the start pose, the robot box and flown trajectories.

use std::path::Path;

use anyhow::Context;
use plotters::prelude::*;
use world::Coverage;
use world::coverage::Projection;

/// Registers the bundled DejaVu font once, so figures need no system fonts.
pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // A bundled, known-good font cannot fail to parse; if it did, text would be missing.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// One flown run as drawn over the views.
struct Track {
    /// Legend entry: planner and seed.
    label: String,
    /// Robot positions at 1 Hz of flight time [m].
    points_m: Vec<[f64; 3]>,
    /// Line colour (by planner).
    colour: RGBColor,
}

impl Track {
    /// Reads a run's `episode.json` (or the file itself); refuses a run of another world.
    fn read(run: &Path, scenario: &scenario::Scenario) -> anyhow::Result<Self> {
        let file = if run.is_dir() {
            run.join("episode.json")
        } else {
            run.to_path_buf()
        };
        let bytes = std::fs::read(&file)
            .map_err(|e| crate::BadInput::at(format!("{}: cannot read", file.display()), e))?;
        let r: sim::EpisodeResult = serde_json::from_slice(&bytes).map_err(|e| {
            crate::BadInput::msg(format!("{}: not an episode.json: {e}", file.display()))
        })?;
        check_world(&r, &file, scenario)?;
        Ok(Track::of(&r))
    }
}

/// Refuses to draw a run over a world it was not flown in: another scenario, or another
/// version of the same one (scenario or mesh file changed since).
fn check_world(
    r: &sim::EpisodeResult,
    file: &Path,
    scenario: &scenario::Scenario,
) -> anyhow::Result<()> {
    {
        if r.scenario.name != scenario.name {
            return Err(crate::BadInput::msg(format!(
                "{}: a run in world `{}`, not `{}`",
                file.display(),
                r.scenario.name,
                scenario.name
            ))
            .into());
        }
        // Same name, edited file: the run would be drawn over geometry it never flew.
        let here = std::fs::read(&scenario.path)
            .map(|bytes| blake3::hash(&bytes).to_hex().to_string())
            .map_err(|e| {
                crate::BadInput::at(format!("{}: cannot read", scenario.path.display()), e)
            })?;
        let mesh_here = match &scenario.world {
            scenario::WorldSpec::Mesh(m) => Some(m.file_hash.clone()),
            scenario::WorldSpec::Tunnels(_) => None,
        };
        if r.scenario.file_hash != here || r.scenario.mesh_file_hash != mesh_here {
            return Err(crate::BadInput::msg(format!(
                "{}: flown in another version of world `{}` (its scenario file's blake3 was {}, \
                 {} now has {here}; or its mesh file changed)",
                file.display(),
                scenario.name,
                r.scenario.file_hash,
                scenario.path.display()
            ))
            .into());
        }
        Ok(())
    }
}

impl Track {
    /// A result as drawn.
    fn of(r: &sim::EpisodeResult) -> Self {
        let collided = if r.collisions > 0 { ", collided" } else { "" };
        Track {
            label: format!("{} seed {}{collided}", r.planner, r.seed),
            points_m: r
                .trajectory
                .iter()
                .map(|(_, p)| p.position_m.to_array())
                .collect(),
            colour: crate::report::colour(&r.planner),
        }
    }
}

/// Renders `file` to the PNG `out`, with the trajectories of the runs in `runs` drawn over it.
pub fn render(file: &Path, out: &Path, runs: &[std::path::PathBuf]) -> anyhow::Result<()> {
    let (scenario, world) = crate::load_world(file)?;
    let tracks = runs
        .iter()
        .map(|r| Track::read(r, &scenario))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let views = Views::of(&world);
    register_font();
    // The image encoder picks the format from the extension, so the temporary file ends in .png.
    let name = out
        .file_name()
        .map_or("world.png".into(), |n| n.to_string_lossy().into_owned());
    let tmp = out.with_file_name(format!(".{name}.part.png"));
    {
        let root = BitMapBackend::new(&tmp, views.size()).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root, &scenario, &views, &tracks)
            .with_context(|| format!("drawing {}", out.display()))?;
        root.present()?;
    }
    std::fs::rename(&tmp, out).with_context(|| format!("writing {}", out.display()))?;
    println!(
        "wrote {} ({}: interior {:.0} m³, {} triangles)",
        out.display(),
        scenario.name,
        views.interior_m3,
        world.triangle_count()
    );
    Ok(())
}

/// Draws the runs `results` over the world of scenario `file` as `out/stem.png` and
/// `out/stem.svg` (the report's Fig. 5); refuses runs of another world or world version.
pub fn render_results(
    file: &Path,
    results: &[&sim::EpisodeResult],
    out: &Path,
    stem: &str,
) -> anyhow::Result<Vec<std::path::PathBuf>> {
    let (scenario, world) = crate::load_world(file)?;
    for r in results {
        check_world(r, file, &scenario)?;
    }
    let view = WorldView {
        scenario: &scenario,
        views: Views::of(&world),
        tracks: results.iter().map(|r| Track::of(r)).collect(),
    };
    Ok(crate::report::save_files(&view, out, stem)?.to_vec())
}

/// A world's views with runs over them, as a report figure.
struct WorldView<'a> {
    scenario: &'a scenario::Scenario,
    views: Views,
    tracks: Vec<Track>,
}

impl crate::report::Figure for WorldView<'_> {
    fn panels(&self) -> usize {
        1
    }

    fn size(&self) -> (u32, u32) {
        self.views.size()
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw(root, self.scenario, &self.views, &self.tracks)
    }
}

/// The two projections of a world's interior.
struct Views {
    top: Projection,
    side: Projection,
    interior_m3: f64,
}

impl Views {
    fn of(world: &world::World) -> Self {
        let coverage = Coverage::new(world, 0.2);
        Views {
            top: coverage.interior_projection(2),
            side: coverage.interior_projection(1),
            interior_m3: coverage.interior_volume_m3(),
        }
    }

    /// Pixels: both views stacked, at most 12 px per metre and about 1100 px wide.
    fn size(&self) -> (u32, u32) {
        let (w, top_h, side_h) = self.layout();
        (w.max(500), top_h + side_h)
    }

    fn layout(&self) -> (u32, u32, u32) {
        let (top, side) = (&self.top, &self.side);
        let px_per_m = (1100.0 / (top.width as f32 * top.voxel_m)).min(12.0);
        let w = (top.width as f32 * top.voxel_m * px_per_m) as u32 + 120;
        let top_h = (top.height as f32 * top.voxel_m * px_per_m) as u32 + 110;
        let side_h = (side.height as f32 * side.voxel_m * px_per_m).max(60.0) as u32 + 110;
        (w, top_h, side_h)
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    scenario: &scenario::Scenario,
    views: &Views,
    tracks: &[Track],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let (_, top_h, _) = views.layout();
    let (upper, lower) = root.split_vertically(top_h);
    let start = scenario.start;
    let (sin, cos) = start.yaw_rad.sin_cos();
    let title = format!("{}: top view (colour = floor height)", scenario.name);
    let top_marker = Marker {
        at: (start.position_m[0], start.position_m[1]),
        heading: (cos, sin),
        half_extents: (0.7, 0.7),
        axes: [0, 1],
    };
    panel(&upper, &views.top, &title, "y [m]", &top_marker, tracks)?;
    // Seen from the side the box spans its yawed x extent and its height.
    let side_marker = Marker {
        at: (start.position_m[0], start.position_m[2]),
        heading: (cos, 0.0),
        half_extents: (0.7 * (cos.abs() + sin.abs()), 0.25),
        axes: [0, 2],
    };
    panel(
        &lower,
        &views.side,
        "side view (x-z, colour = nearest y)",
        "z [m]",
        &side_marker,
        tracks,
    )?;
    Ok(())
}

/// The start pose as drawn on one view.
struct Marker {
    /// Position on the view's axes [m].
    at: (f64, f64),
    /// Heading projected on the view (not normalised when seen from the side).
    heading: (f64, f64),
    /// Half extents of the robot box on the view [m].
    half_extents: (f64, f64),
    /// The world axes the view shows (x-y from the top, x-z from the side).
    axes: [usize; 2],
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: &Projection,
    title: &str,
    y_label: &str,
    marker: &Marker,
    tracks: &[Track],
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let x0 = f64::from(p.origin_m[0]);
    let y0 = f64::from(p.origin_m[1]);
    let v = f64::from(p.voxel_m);
    let (x1, y1) = (x0 + f64::from(p.width) * v, y0 + f64::from(p.height) * v);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x [m]")
        .y_desc(y_label)
        .label_style(("sans-serif", 12))
        .draw()?;
    let (lo, hi) = p
        .lowest
        .iter()
        .flatten()
        .fold((u32::MAX, 0), |(lo, hi), &d| (lo.min(d), hi.max(d)));
    let span = f64::from(hi.saturating_sub(lo).max(1));
    let cells = p.lowest.iter().enumerate().filter_map(|(i, d)| {
        let d = (*d)?;
        let (col, row) = ((i as u32 % p.width) as f64, (i as u32 / p.width) as f64);
        let t = f64::from(d - lo) / span;
        let colour = plotters::style::colors::colormaps::ViridisRGB::get_color(t);
        Some(Rectangle::new(
            [
                (x0 + col * v, y0 + row * v),
                (x0 + (col + 1.0) * v, y0 + (row + 1.0) * v),
            ],
            colour.filled(),
        ))
    });
    chart.draw_series(cells)?;
    // Start pose: the robot box outline and a heading arrow.
    let (sx, sy) = marker.at;
    let (hx, hy) = marker.heading;
    let (bx, by) = marker.half_extents;
    let (c, s) = if marker.heading.1 == 0.0 {
        (1.0, 0.0)
    } else {
        (hx, hy)
    };
    let corners: Vec<(f64, f64)> = [(-bx, -by), (bx, -by), (bx, by), (-bx, by), (-bx, -by)]
        .iter()
        .map(|(u, v)| (sx + c * u - s * v, sy + s * u + c * v))
        .collect();
    chart.draw_series(std::iter::once(PathElement::new(
        corners,
        RED.stroke_width(2),
    )))?;
    let tip = (sx + 3.0 * hx, sy + 3.0 * hy);
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(sx, sy), tip],
        RED.stroke_width(3),
    )))?;
    chart.draw_series(std::iter::once(Circle::new(tip, 4, RED.filled())))?;
    let axes = marker.axes;
    // Earlier tracks are drawn wider and translucent, so a later one flown over the same
    // ground stays visible inside it.
    for (i, t) in tracks.iter().enumerate() {
        let line = t.points_m.iter().map(|p| (p[axes[0]], p[axes[1]]));
        let colour = t.colour;
        let width = 2 + 3 * (tracks.len() - 1 - i) as u32;
        chart
            .draw_series(std::iter::once(PathElement::new(
                line.collect::<Vec<_>>(),
                colour
                    .mix(if i + 1 == tracks.len() { 1.0 } else { 0.6 })
                    .stroke_width(width),
            )))?
            .label(t.label.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3))
            });
        if let Some(end) = t.points_m.last() {
            let end = (end[axes[0]], end[axes[1]]);
            chart.draw_series(std::iter::once(Cross::new(end, 5, colour.stroke_width(2))))?;
        }
    }
    if !tracks.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()?;
    }
    Ok(())
}
