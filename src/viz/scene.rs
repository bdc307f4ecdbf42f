//! The static part of a recording, logged once: the world's axes, each series' name and style,
//! each point's colour and size, and the links' boxes.

use rerun::{Color, RecordingStream};

use super::{VizError, log_err, paths};
use crate::model::RobotModel;

pub(super) const GREY: Color = Color(rerun::datatypes::Rgba32(0x9696_96ff));

fn point_color(path: &str) -> Color {
    match path {
        paths::ZMP_MEASURED => Color::from_rgb(230, 40, 40),
        paths::ZMP_DESIRED => Color::from_rgb(255, 150, 0),
        paths::ZMP_MODIFIABLE => Color::from_rgb(170, 60, 220),
        paths::CP_MEASURED => Color::from_rgb(40, 110, 255),
        paths::CP_REFERENCE => Color::from_rgb(30, 190, 60),
        paths::COM_TARGET => Color::from_rgb(240, 220, 0),
        paths::COM_MEASURED => Color::from_rgb(0, 210, 210),
        paths::COM_TRUE => Color::from_rgb(255, 255, 255),
        _ => GREY,
    }
}

/// The colour of a plotted series: the same meaning has the same colour in every panel and in
/// the 3D scene (the reference CP green, the measured CP blue, the desired ZMP orange, the
/// measured ZMP red); P and Q, and left and right, differ. `None`: the viewer's own.
pub(super) fn series_color(path: &str) -> Option<Color> {
    let (r, g, b) = match path {
        paths::CP_X_REFERENCE | paths::CP_Y_REFERENCE => (30, 190, 60),
        paths::CP_X_MEASURED | paths::CP_Y_MEASURED => (40, 110, 255),
        paths::ZMP_X_DESIRED | paths::ZMP_Y_DESIRED => (255, 150, 0),
        paths::ZMP_X_MEASURED | paths::ZMP_Y_MEASURED => (230, 40, 40),
        paths::CP_ERROR => (40, 110, 255),
        paths::MWPG_P => (170, 60, 220),
        paths::MWPG_Q => (0, 200, 170),
        paths::MWPG_T => (240, 220, 0),
        paths::MWPG_TSW => (255, 120, 190),
        paths::MWPG_LAMBDA => (255, 255, 255),
        p if p.ends_with("_l") || p.contains("/left/") => (80, 160, 255),
        p if p.ends_with("_r") || p.contains("/right/") => (255, 110, 110),
        _ => return None,
    };
    Some(Color::from_rgb(r, g, b))
}

/// What the colours of the top view mean (its legend, [`paths::TOP_LEGEND`]).
pub(super) const TOP_LEGEND: &str = "**top view** (x forward →, y left ↑, m)\n\n\
     - red dot: measured ZMP · orange: desired ZMP\n\
     - blue dot: measured CP · green: reference CP, and its curve over the phase\n\
     - cyan dot: estimated COM\n\
     - white outline: support foot · yellow: where the swing foot lands\n\
     - grey / pink outlines: the landing commanded / adjusted by a step adjustment\n\
     - purple: the allowable ZMP region (dim: the robot's own)";

/// The 3D points of a tick.
const POINT_PATHS: [&str; 10] = [
    paths::ZMP_MEASURED,
    paths::ZMP_DESIRED,
    paths::ZMP_MODIFIABLE,
    paths::ZMP_NOMINAL,
    paths::CP_MEASURED,
    paths::CP_REFERENCE,
    paths::COM_NOMINAL,
    paths::COM_TARGET,
    paths::COM_MEASURED,
    paths::COM_TRUE,
];

/// The scalars of a tick.
const SCALAR_PATHS: [&str; 21] = [
    paths::CP_X_REFERENCE,
    paths::CP_X_MEASURED,
    paths::CP_Y_REFERENCE,
    paths::CP_Y_MEASURED,
    paths::CP_ERROR,
    paths::ZMP_X_DESIRED,
    paths::ZMP_X_MEASURED,
    paths::ZMP_Y_DESIRED,
    paths::ZMP_Y_MEASURED,
    paths::MWPG_P,
    paths::MWPG_Q,
    paths::MWPG_T,
    paths::MWPG_TSW,
    paths::MWPG_LAMBDA,
    paths::TORSO_HEIGHT,
    paths::TORSO_TILT,
    paths::PHASE,
    paths::SOLE_TILT[0],
    paths::SOLE_TILT[1],
    paths::SOLE_TILT[2],
    paths::SOLE_TILT[3],
];

const TOP_PATHS: [&str; 5] = [
    paths::TOP_ZMP_MEASURED,
    paths::TOP_ZMP_DESIRED,
    paths::TOP_CP_MEASURED,
    paths::TOP_CP_REFERENCE,
    paths::TOP_COM_MEASURED,
];

/// Plane coordinates of the top view: x → right, y (left) → up.
pub(super) fn top(p: [f64; 2]) -> [f32; 2] {
    [p[0] as f32, -p[1] as f32]
}

/// Logs the static scene; returns each link's entity path, in the model's order.
pub(super) fn log_static_scene(
    rec: &RecordingStream,
    model: &RobotModel,
) -> Result<Vec<String>, VizError> {
    rec.log_static(paths::WORLD, &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
        .map_err(log_err)?;
    rec.log_static(
        paths::TOP_LEGEND,
        &rerun::TextDocument::new(TOP_LEGEND).with_media_type(rerun::MediaType::markdown()),
    )
    .map_err(log_err)?;
    for path in POINT_PATHS {
        let radius = if path.starts_with("world/com") {
            0.006
        } else {
            0.005
        };
        rec.log_static(
            path,
            &rerun::Points3D::update_fields()
                .with_radii([radius])
                .with_colors([point_color(path)]),
        )
        .map_err(log_err)?;
    }
    for path in TOP_PATHS {
        let world = path.replacen("top/", "world/", 1);
        rec.log_static(
            path,
            &rerun::Points2D::update_fields()
                .with_radii([0.006])
                .with_colors([point_color(&world)]),
        )
        .map_err(log_err)?;
    }
    for path in SCALAR_PATHS
        .iter()
        .chain(&paths::COMMAND)
        .chain(&paths::SOLE_LIFT)
        .chain(&paths::BUS)
    {
        // The last segment names the series; the ankle tilts and sole lifts say which foot.
        let name = match path
            .strip_prefix("plots/ankle/")
            .or_else(|| path.strip_prefix("plots/feet/"))
        {
            Some(rest) => rest.replace('/', " "),
            None => path.rsplit('/').next().unwrap_or(path).to_owned(),
        };
        let mut lines = rerun::SeriesLines::new().with_names([name.as_str()]);
        if let Some(color) = series_color(path) {
            lines = lines.with_colors([color]);
        }
        // Logged on change: drawn as a staircase, never as ramps between changes.
        if path.starts_with("plots/mwpg/")
            || path.starts_with("plots/command/")
            || *path == paths::PHASE
        {
            lines = lines.with_interpolation_mode(rerun::components::InterpolationMode::StepAfter);
        }
        rec.log_static(*path, &lines).map_err(log_err)?;
    }
    let mut link_paths = Vec::new();
    for link in model.links() {
        let path = paths::link(&link.name);
        if !link.collision_boxes.is_empty() {
            let boxes = &link.collision_boxes;
            let centers = boxes.iter().map(|b| {
                let t = b.link_from_box.translation.vector;
                [t.x as f32, t.y as f32, t.z as f32]
            });
            let halves = boxes.iter().map(|b| b.half_extents.map(|h| h as f32));
            let quats = boxes.iter().map(|b| {
                let q = b.link_from_box.rotation.coords;
                rerun::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32])
            });
            rec.log_static(
                path.as_str(),
                &rerun::Boxes3D::from_centers_and_half_sizes(
                    centers,
                    halves.map(|h: nalgebra::Vector3<f32>| [h.x, h.y, h.z]),
                )
                .with_quaternions(quats)
                .with_colors([Color::from_rgb(90, 100, 120)])
                .with_fill_mode(rerun::FillMode::Solid),
            )
            .map_err(log_err)?;
        }
        link_paths.push(path);
    }
    Ok(link_paths)
}
