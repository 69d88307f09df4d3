//! Every shipped scenario under `scenarios/` loads, and the worlds keep the promises the
//! README makes (start pose in free space, section sizes, tunnel lengths).

#![allow(clippy::unwrap_used)] // tests may unwrap, helpers included

use std::path::{Path, PathBuf};

use glam::DVec3;
use scenario::geometry::TunnelSdf;
use scenario::{CrossSection, Scenario, TunnelGraph, WorldSpec, load};

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

fn yaml_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            yaml_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "yaml") {
            out.push(path);
        }
    }
}

fn all() -> Vec<(PathBuf, Scenario)> {
    let mut files = Vec::new();
    yaml_files(&scenarios_dir(), &mut files);
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let s = load(&p).unwrap_or_else(|e| panic!("{e}"));
            (p, s)
        })
        .collect()
}

fn graph(s: &Scenario) -> &TunnelGraph {
    match &s.world {
        WorldSpec::Tunnels(t) => t,
        WorldSpec::Mesh(_) => panic!("{}: tunnel world expected", s.name),
    }
}

fn length(t: &TunnelGraph) -> f64 {
    t.segments
        .iter()
        .map(|s| {
            DVec3::from(t.nodes[s.from].position_m).distance(DVec3::from(t.nodes[s.to].position_m))
        })
        .sum()
}

#[test]
fn every_shipped_scenario_loads() {
    let all = all();
    let names: Vec<&str> = all.iter().map(|(_, s)| s.name.as_str()).collect();
    assert_eq!(all.len(), 17, "{names:?}");
    for (p, s) in &all {
        let stem = p.file_stem().unwrap().to_string_lossy();
        assert_eq!(s.name, stem, "name matches the file name");
        assert!(!s.description.is_empty(), "{stem}: description");
        let text = std::fs::read_to_string(p).unwrap();
        assert!(text.starts_with("# "), "{stem}: comment header");
    }
}

#[test]
fn start_poses_are_free_and_away_from_dead_ends() {
    for (_, s) in all() {
        let t = graph(&s);
        let sdf = TunnelSdf::new(t);
        let p = DVec3::from(s.start.position_m);
        let (c, sn) = (s.start.yaw_rad.cos(), s.start.yaw_rad.sin());
        // Robot box 1.4 x 1.4 x 0.5 m, yawed; every corner at least 0.3 m inside free space.
        for dx in [-0.7, 0.7] {
            for dy in [-0.7, 0.7] {
                for dz in [-0.25, 0.25] {
                    let q = p + DVec3::new(c * dx - sn * dy, sn * dx + c * dy, dz);
                    let d = sdf.distance(q);
                    assert!(d < -0.3, "{}: box corner {q} has distance {d}", s.name);
                }
            }
        }
        // At least 3 m from every dead end (flat caps sit at the dead-end nodes).
        for (i, n) in t.nodes.iter().enumerate() {
            let degree = t
                .segments
                .iter()
                .filter(|g| g.from == i || g.to == i)
                .count();
            if degree == 1 {
                let d = p.distance(DVec3::from(n.position_m));
                assert!(
                    d >= 3.0,
                    "{}: start {d:.2} m from dead end {}",
                    s.name,
                    n.id
                );
            }
        }
    }
}

#[test]
fn training_worlds_are_circular_and_40_to_120_m() {
    let train: Vec<_> = all()
        .into_iter()
        .filter(|(p, _)| p.parent().unwrap().ends_with("train"))
        .collect();
    assert_eq!(train.len(), 14);
    for (_, s) in &train {
        let t = graph(s);
        for g in &t.segments {
            for sec in [g.section, g.section_end] {
                let CrossSection::Circle { radius_m } = sec else {
                    panic!("{}: circle expected", s.name)
                };
                assert!(
                    (1.5..=4.0).contains(&radius_m),
                    "{}: radius {radius_m}",
                    s.name
                );
            }
        }
        let l = length(t);
        assert!((40.0..=120.0).contains(&l), "{}: {l} m", s.name);
        assert!((300.0..=600.0).contains(&s.mission_budget_s), "{}", s.name);
    }
}

#[test]
fn mine_keeps_its_promises() {
    let (_, mine) = all().into_iter().find(|(_, s)| s.name == "mine").unwrap();
    let t = graph(&mine);
    assert!(length(t) >= 300.0, "{}", length(t));
    let junctions = (0..t.nodes.len())
        .filter(|&i| {
            t.segments
                .iter()
                .filter(|g| g.from == i || g.to == i)
                .count()
                >= 3
        })
        .count();
    assert!(junctions >= 3);
    assert!(t.roughness.is_some());
    let incline = t.segments.iter().any(|g| {
        let d = DVec3::from(t.nodes[g.to].position_m) - DVec3::from(t.nodes[g.from].position_m);
        let slope = d.z.abs().atan2(d.truncate().length()).to_degrees();
        (8.0..=12.0).contains(&slope)
    });
    assert!(incline, "a ~10 deg incline");
    let (lo, hi) = TunnelSdf::new(t).bounds();
    let size = hi - lo;
    assert!(size.x <= 160.0 && size.y <= 160.0, "{size}");
}

/// Every obstruction leaves a free 2.5 m wide x 2 m high window in every cross-section of
/// the tunnel it sits in.
#[test]
fn obstructions_leave_a_gap() {
    for (_, s) in all() {
        let t = graph(&s);
        let sdf = TunnelSdf::new(t);
        for o in &t.obstructions {
            let c = DVec3::from(match *o {
                scenario::Obstruction::Rubble { base_center_m, .. } => base_center_m,
                scenario::Obstruction::Block { center_m, .. } => center_m,
            });
            // The segment whose centreline passes closest (horizontally).
            let (a, b) = t
                .segments
                .iter()
                .map(|g| {
                    (
                        DVec3::from(t.nodes[g.from].position_m),
                        DVec3::from(t.nodes[g.to].position_m),
                    )
                })
                .min_by(|x, y| {
                    let d = |(a, b): &(DVec3, DVec3)| {
                        let (a2, b2, c2) = (a.truncate(), b.truncate(), c.truncate());
                        let t =
                            ((c2 - a2).dot(b2 - a2) / (b2 - a2).length_squared()).clamp(0.0, 1.0);
                        (a2 + (b2 - a2) * t).distance(c2)
                    };
                    d(x).total_cmp(&d(y))
                })
                .unwrap();
            let axis = (b - a).truncate().normalize();
            let lateral = DVec3::new(-axis.y, axis.x, 0.0);
            let along_c = (c - a).truncate().dot(axis);
            for k in -6..=6 {
                let along = along_c + 0.5 * f64::from(k);
                let frac = along / (b - a).truncate().length();
                let centre = a + (b - a) * frac;
                let window_fits = (-8..=8).any(|iu| {
                    (-8..=8).any(|iv| {
                        let (u0, v0) = (0.25 * f64::from(iu), 0.25 * f64::from(iv));
                        (0..=10).all(|i| {
                            (0..=8).all(|j| {
                                let u = u0 - 1.25 + 0.25 * f64::from(i);
                                let v = v0 - 1.0 + 0.25 * f64::from(j);
                                sdf.distance(centre + lateral * u + DVec3::Z * v) < 0.0
                            })
                        })
                    })
                });
                assert!(
                    window_fits,
                    "{}: no 2.5 x 2 m window {along:.1} m along",
                    s.name
                );
            }
        }
    }
}

#[test]
fn shipped_worlds_fit_the_machine_limits_ten_times_over() {
    use scenario::limits;
    for (_, s) in all() {
        let t = graph(&s);
        let sdf = TunnelSdf::new(t);
        let cost = sdf.meshing_cost(t.mesh_resolution_m);
        let (lo, hi) = sdf.bounds();
        let voxels = limits::evaluation_voxels((hi - lo).to_array());
        assert!(
            cost.triangles * 10.0 < limits::MAX_MESHING_TRIANGLES
                && cost.chunks * 10.0 < limits::MAX_MESHING_CHUNKS
                && voxels * 10.0 < limits::MAX_EVALUATION_VOXELS,
            "{}: {cost:?}, {voxels:.2e} voxels",
            s.name
        );
    }
}

#[test]
fn the_meshing_estimate_bounds_the_mesh_made() {
    let p = scenarios_dir().join("eval/t-junction.yaml");
    let s = load(&p).unwrap();
    let t = graph(&s);
    let cost = TunnelSdf::new(t).meshing_cost(t.mesh_resolution_m);
    let sdf = TunnelSdf::new(t);
    // No simplification: the raw surface-nets mesh.
    let mesh = sdf.mesh(t.mesh_resolution_m, 0.0);
    let made = mesh.triangles.len() as f64;
    assert!(
        made <= cost.triangles && cost.triangles <= 4.0 * made,
        "estimate {:.0} against {made} triangles made",
        cost.triangles
    );
}
