//! Plots of the offline scenarios: N_MV along the car body floor, and roll angle,
//! wind and wheel unloading against time; the study's comparisons.

use std::path::Path;

use hisrig_model::scenario::{CrosswindResult, RideResult};

use crate::plot::{write_png, Panel, Series};

/// N_MV along the floor, one panel per lateral line of the layout, a series per run.
pub fn nmv_floor(path: &Path, runs: &[(String, &RideResult)]) -> anyhow::Result<()> {
    let Some((_, first)) = runs.first() else {
        return Ok(());
    };
    let mut lines: Vec<f64> = first.layout.points().iter().map(|p| p.y_m).collect();
    lines.sort_by(|a, b| b.total_cmp(a));
    lines.dedup();
    let panels: Vec<Panel> = lines
        .iter()
        .map(|&y| {
            let side = match y {
                y if y > 0.0 => "left",
                y if y < 0.0 => "right",
                _ => "centre line",
            };
            Panel {
                title: format!("y = {y:+.2} m ({side})"),
                x_label: "position along the car body from its centre [m] (front +)".into(),
                y_label: "N_MV".into(),
                series: runs
                    .iter()
                    .map(|(name, r)| {
                        let (x, v): (Vec<f64>, Vec<f64>) = r
                            .layout
                            .points()
                            .iter()
                            .zip(&r.nmv_per_point)
                            .filter(|(p, _)| p.y_m == y)
                            .map(|(p, n)| (p.x_m, n.nmv))
                            .unzip();
                        Series {
                            label: name.clone(),
                            x,
                            y: v,
                            ..Default::default()
                        }
                    })
                    .collect(),
                log_x: false,
            }
        })
        .collect();
    let rows = panels.len() as u32;
    write_png(
        path,
        "Ride comfort N_MV (EN 12299 standard method) along the car body floor",
        &panels,
        1,
        1300,
        120 + 380 * rows,
    )?;
    Ok(())
}

/// Roll angle, wind and unloading index against time, a series per run.
pub fn crosswind(path: &Path, runs: &[(String, &CrosswindResult)]) -> anyhow::Result<()> {
    type Pick = fn(&CrosswindResult, usize) -> f64;
    let quantities: [(&str, &str, Pick); 3] = [
        ("Car body roll angle", "roll [deg]", |r, i| {
            r.history.roll_rad[i].to_degrees()
        }),
        (
            "Unloading index, front bogie (2 Hz filtered)",
            "UI",
            |r, i| r.history.ui[i],
        ),
        (
            "Crosswind (filtered over the car length)",
            "wind [m/s]",
            |r, i| r.history.wind_mps[i],
        ),
    ];
    let panels: Vec<Panel> = quantities
        .iter()
        .map(|(title, y_label, pick)| Panel {
            title: (*title).into(),
            x_label: "time [s]".into(),
            y_label: (*y_label).into(),
            series: runs
                .iter()
                .map(|(name, r)| Series {
                    label: name.clone(),
                    x: r.history.t_s.clone(),
                    y: (0..r.history.t_s.len()).map(|i| pick(r, i)).collect(),
                    ..Default::default()
                })
                .collect(),
            log_x: false,
        })
        .collect();
    write_png(path, "Crosswind gust", &panels, 1, 1300, 1200)?;
    Ok(())
}

/// One panel per index, x = the k1z change (%), a series per damper curve, and
/// the HIS layout as a point at its spring stiffness.
pub fn study_grid(path: &Path, rows: &[super::StudyRow]) -> anyhow::Result<()> {
    type Pick = fn(&super::StudyRow) -> f64;
    let quantities: [(&str, &str, Pick); 3] = [
        ("Ride comfort: mean N_MV", "N_MV", |r| r.nmv_mean),
        ("Crosswind: unloading index, front bogie", "UI max", |r| {
            r.ui_max
        }),
        ("Crosswind: car body roll", "roll max [deg]", |r| {
            r.roll_max_deg
        }),
    ];
    let find = |name: &str| rows.iter().find(|r| r.config == name);
    let panels: Vec<Panel> = quantities
        .iter()
        .map(|(title, y_label, pick)| {
            let mut series: Vec<Series> = ["low", "std", "high"]
                .iter()
                .enumerate()
                .map(|(col, curve)| {
                    let (x, y): (Vec<f64>, Vec<f64>) = [-50.0, 0.0, 50.0]
                        .iter()
                        .enumerate()
                        .filter_map(|(row, &dk)| {
                            let r = find(&format!("type{}", row * 3 + col + 1))?;
                            Some((dk, pick(r)))
                        })
                        .unzip();
                    Series {
                        label: format!("damping {curve}"),
                        x,
                        y,
                        ..Default::default()
                    }
                })
                .collect();
            if let Some(his) = find("his") {
                series.push(Series {
                    label: "HIS (k1z -50 %, no dampers)".into(),
                    x: vec![-50.0],
                    y: vec![pick(his)],
                    ..Default::default()
                });
            }
            Panel {
                title: (*title).into(),
                x_label: "primary vertical stiffness k1z change [%]".into(),
                y_label: (*y_label).into(),
                series,
                log_x: false,
            }
        })
        .collect();
    write_png(
        path,
        "The nine train types (k1z -50/0/+50 %, dampers low/std/high) and the HIS layout",
        &panels,
        3,
        1800,
        640,
    )?;
    Ok(())
}

/// The four-way comparison: each index relative to Type 5, per configuration.
pub fn study_comparison(
    path: &Path,
    rows: &[super::StudyRow],
    names: &[&str],
) -> anyhow::Result<()> {
    type Pick = fn(&super::StudyRow) -> f64;
    let quantities: [(&str, Pick); 3] = [
        ("mean N_MV", |r| r.nmv_change_pct),
        ("UI max", |r| r.ui_change_pct),
        ("roll max", |r| r.roll_change_pct),
    ];
    let picked: Vec<&super::StudyRow> = names
        .iter()
        .filter_map(|n| rows.iter().find(|r| r.config == *n))
        .collect();
    let order = picked
        .iter()
        .enumerate()
        .map(|(i, r)| format!("{} = {}", i + 1, r.config))
        .collect::<Vec<_>>()
        .join(", ");
    let panel = Panel {
        title: format!("Change against Type 5 ({order})"),
        x_label: "configuration (see title)".into(),
        y_label: "change against Type 5 [%]".into(),
        // Bars drawn as vertical strokes from zero, side by side per configuration
        // (a NaN between them breaks the line).
        series: quantities
            .iter()
            .enumerate()
            .map(|(j, (label, pick))| {
                let offset = (j as f64 - 1.0) * 0.12;
                let mut x = Vec::new();
                let mut y = Vec::new();
                for (i, r) in picked.iter().enumerate() {
                    let at = (i + 1) as f64 + offset;
                    x.extend([at, at, f64::NAN]);
                    y.extend([0.0, pick(r), f64::NAN]);
                }
                Series {
                    label: (*label).into(),
                    x,
                    y,
                    line_width_px: Some(28),
                    ..Default::default()
                }
            })
            .collect(),
        log_x: false,
    };
    write_png(
        path,
        "Type 1 / Type 5 / Type 9 / HIS",
        &[panel],
        1,
        1100,
        700,
    )?;
    Ok(())
}
