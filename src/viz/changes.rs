//! The parts of a recording logged when they change: footprints, the support and target feet,
//! the step adjustment's two landings, the allowable regions, the reference-CP curve, command
//! changes and the walking method's events.

use rerun::{Color, LineStrips2D, LineStrips3D, RecordingStream};

use super::records::{EventRecord, log_record};
use super::scene::{GREY, top};
use super::{Frame, VizError, log_err, paths};
use crate::Side;
use crate::display::{Cm, Deg};
use crate::model::SoleFootprint;
use crate::walking::command::Command;
use crate::walking::events::WalkEvent;
use crate::walking::geometry::Pose2;

/// Footprints kept per foot on `world/footprints/{left,right}` (the last 50 m or so of walking).
pub const MAX_FOOTPRINTS: usize = 100;

/// What was last logged of the things logged on change.
#[derive(Default)]
pub(super) struct LoggedChanges {
    region: Option<[[f64; 2]; 4]>,
    robot_region: Option<[[f64; 2]; 4]>,
    support: Option<([bool; 2], [Pose2; 2])>,
    target: Option<Option<Pose2>>,
    /// The commanded and the adjusted landing while a step adjustment is in force.
    adjusted: Option<Option<(Pose2, Pose2)>>,
    curve: Option<([f64; 2], [f64; 2])>,
    footprints: [Vec<Pose2>; 2],
}

fn outline(foot: &Pose2, sole: &SoleFootprint) -> [[f64; 2]; 5] {
    let c = [
        [sole.x_min, sole.y_min],
        [sole.x_max, sole.y_min],
        [sole.x_max, sole.y_max],
        [sole.x_min, sole.y_max],
        [sole.x_min, sole.y_min],
    ];
    c.map(|p| foot.transform_point(p))
}

/// Lines on the ground, logged on `world` (in the 3D scene, at height `z` above the floor so that
/// they are not hidden in it) and on `top_path` (the top view). `style`: colour, radius (m), z (m).
fn log_outlines(
    rec: &RecordingStream,
    world: &str,
    top_path: &str,
    strips: &[Vec<[f64; 2]>],
    (color, radius, z): (Color, f32, f64),
) -> Result<(), VizError> {
    rec.log(
        world,
        &LineStrips3D::new(strips.iter().map(|s| strip3(s, z)))
            .with_colors([color])
            .with_radii([radius]),
    )
    .map_err(log_err)?;
    rec.log(
        top_path,
        &LineStrips2D::new(
            strips
                .iter()
                .map(|s| s.iter().map(|p| top(*p)).collect::<Vec<_>>()),
        )
        .with_colors([color])
        .with_radii([radius]),
    )
    .map_err(log_err)
}

fn strip3(points: &[[f64; 2]], z: f64) -> Vec<[f32; 3]> {
    points
        .iter()
        .map(|p| [p[0] as f32, p[1] as f32, z as f32])
        .collect()
}

fn closed(points: &[[f64; 2]; 4]) -> [[f64; 2]; 5] {
    [points[0], points[1], points[2], points[3], points[0]]
}

/// "F_l 4.0 → 8.0 cm, S_l 7.4 → 6.4 cm" for the fields that differ; `None` if none does.
#[must_use]
pub fn command_change(before: &Command, after: &Command) -> Option<String> {
    const NAMES: [&str; 10] = [
        "T_lss", "T_rss", "T_lds", "T_rds", "F_l", "F_r", "S_l", "S_r", "θ_l", "θ_r",
    ];
    let (b, a) = (before.to_array(), after.to_array());
    let parts: Vec<String> = before
        .changed_fields(after)
        .map(|i| match i {
            0..=3 => format!("{} {:.3} → {:.3} s", NAMES[i], b[i], a[i]),
            4..=7 => format!("{} {} → {} cm", NAMES[i], Cm(b[i]), Cm(a[i])),
            _ => format!("{} {} → {}°", NAMES[i], Deg(b[i]), Deg(a[i])),
        })
        .collect();
    (!parts.is_empty()).then(|| parts.join(", "))
}

/// Footprints, support and target, region, reference curve, command changes and the
/// method's events: logged when they change.
pub(super) fn log_changes(
    rec: &RecordingStream,
    shown: &mut LoggedChanges,
    soles: [SoleFootprint; 2],
    frame: &Frame<'_>,
) -> Result<(), VizError> {
    let out = frame.out;
    let foot_strip = |side: Side, pose: &Pose2| outline(pose, &soles[side.index()]);
    // Every placed foot so far: the two starting feet, then each landing.
    let mut footprints_changed = shown.footprints[0].is_empty();
    if footprints_changed {
        for side in Side::BOTH {
            shown.footprints[side.index()].push(out.footholds[side.index()]);
        }
    }
    for e in out.events.iter() {
        if let WalkEvent::Landing { foot, pose, .. } = e {
            let list = &mut shown.footprints[foot.index()];
            list.push(*pose);
            // Each landing re-logs the list: bounded, so hours of driving stay cheap.
            if list.len() > MAX_FOOTPRINTS {
                list.remove(0);
            }
            footprints_changed = true;
        }
    }
    if footprints_changed {
        let mut all_top = Vec::new();
        for (side, path, color) in [
            (
                Side::Left,
                paths::FOOTPRINTS_LEFT,
                Color::from_rgb(80, 160, 255),
            ),
            (
                Side::Right,
                paths::FOOTPRINTS_RIGHT,
                Color::from_rgb(255, 110, 110),
            ),
        ] {
            let strips: Vec<Vec<[f32; 3]>> = shown.footprints[side.index()]
                .iter()
                .map(|p| strip3(&foot_strip(side, p), 0.001))
                .collect();
            all_top.extend(
                shown.footprints[side.index()]
                    .iter()
                    .map(|p| foot_strip(side, p).map(top).to_vec()),
            );
            rec.log(
                path,
                &LineStrips3D::new(strips)
                    .with_colors([color])
                    .with_radii([0.001]),
            )
            .map_err(log_err)?;
        }
        rec.log(
            paths::TOP_FOOTPRINTS,
            &LineStrips2D::new(all_top)
                .with_colors([GREY])
                .with_radii([0.001]),
        )
        .map_err(log_err)?;
    }
    let support = (out.contacts, out.footholds);
    if shown.support != Some(support) {
        shown.support = Some(support);
        let strips: Vec<Vec<[f64; 2]>> = Side::BOTH
            .into_iter()
            .filter(|s| out.contacts[s.index()])
            .map(|s| foot_strip(s, &out.footholds[s.index()]).to_vec())
            .collect();
        let style = (Color::from_rgb(255, 255, 255), 0.0015, 0.002);
        log_outlines(
            rec,
            paths::FOOTPRINTS_SUPPORT,
            paths::TOP_SUPPORT,
            &strips,
            style,
        )?;
    }
    if shown.target != Some(out.swing_target) {
        shown.target = Some(out.swing_target);
        let strips: Vec<Vec<[f64; 2]>> = match (out.swing, out.swing_target) {
            (Some(side), Some(pose)) => vec![foot_strip(side, &pose).to_vec()],
            _ => Vec::new(),
        };
        let style = (Color::from_rgb(255, 200, 0), 0.0015, 0.002);
        log_outlines(
            rec,
            paths::FOOTPRINTS_TARGET,
            paths::TOP_TARGET,
            &strips,
            style,
        )?;
    }
    let adjusted = match (out.swing, out.commanded_target, out.swing_target) {
        (Some(_), Some(c), Some(a)) if c != a => Some((c, a)),
        _ => None,
    };
    if shown.adjusted != Some(adjusted) {
        shown.adjusted = Some(adjusted);
        let side = out.swing.unwrap_or(Side::Left);
        for (pose, world, top_path, color) in [
            (
                adjusted.map(|a| a.0),
                paths::FOOTSTEPS_COMMANDED,
                paths::TOP_FOOTSTEPS_COMMANDED,
                Color::from_rgb(150, 150, 150),
            ),
            (
                adjusted.map(|a| a.1),
                paths::FOOTSTEPS_ADJUSTED,
                paths::TOP_FOOTSTEPS_ADJUSTED,
                Color::from_rgb(255, 60, 200),
            ),
        ] {
            let strips: Vec<Vec<[f64; 2]>> = pose
                .map(|p| foot_strip(side, &p).to_vec())
                .into_iter()
                .collect();
            log_outlines(rec, world, top_path, &strips, (color, 0.0015, 0.003))?;
        }
    }
    if shown.region != Some(out.region) {
        shown.region = Some(out.region);
        let ring = vec![closed(&out.region).to_vec()];
        let style = (Color::from_rgb(170, 60, 220), 0.001, 0.003);
        log_outlines(rec, paths::ZMP_REGION, paths::TOP_REGION, &ring, style)?;
    }
    if out.robot_region != out.region && shown.robot_region != Some(out.robot_region) {
        shown.robot_region = Some(out.robot_region);
        let ring = vec![closed(&out.robot_region).to_vec()];
        let style = (Color::from_rgb(110, 70, 150), 0.0007, 0.003);
        log_outlines(
            rec,
            paths::ZMP_ROBOT_REGION,
            paths::TOP_ROBOT_REGION,
            &ring,
            style,
        )?;
    }
    let curve = &out.reference_curve;
    let ends = (curve[0], curve[curve.len() - 1]);
    if shown.curve != Some(ends) {
        shown.curve = Some(ends);
        let style = (Color::from_rgb(30, 190, 60), 0.001, 0.004);
        let path3 = paths::CP_REFERENCE_CURVE;
        log_outlines(
            rec,
            path3,
            paths::TOP_REFERENCE_CURVE,
            &[curve.to_vec()],
            style,
        )?;
    }
    if let Some([before, after]) = frame.command_change {
        log_record(rec, &EventRecord::command_change(out.t_s, &before, &after))?;
    }
    for event in out.events.iter() {
        log_record(rec, &EventRecord::Walk { event: *event })?;
    }
    Ok(())
}
