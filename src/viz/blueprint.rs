//! The default layout of a capwalk recording: nothing needs clicking (method.md §6). Left: the 3D scene
//! above the top view. Middle: CP and ZMP per axis, reference/desired against measured. Right: the
//! MWPG parameters, the CP error, the command in force and the event log. The loop period of live
//! runs sits under the ZMP plots.

use rerun::blueprint::{
    Blueprint, BlueprintPanel, Horizontal, SelectionPanel, Spatial2DView, Spatial3DView,
    TextLogView, TimePanel, TimeSeriesView, Vertical,
};

/// The default blueprint.
#[must_use]
pub fn default_blueprint() -> Blueprint {
    let plot = |name: &str, origin: &str| TimeSeriesView::new(name).with_origin(origin).into();
    let plot_of = |name: &str, contents: &[&str]| {
        TimeSeriesView::new(name)
            .with_origin("/plots")
            .with_contents(contents.iter().map(|c| (*c).to_owned()))
            .into()
    };
    Blueprint::new(Horizontal::new([
        Vertical::new([
            Spatial3DView::new("robot").with_origin("/world").into(),
            Spatial2DView::new("top view (x forward →, y left ↑), m")
                .with_origin("/top")
                .into(),
        ])
        .into(),
        Vertical::new([
            plot("CP x (m)", "/plots/cp/x"),
            plot("CP y (m)", "/plots/cp/y"),
            plot("ZMP x (m)", "/plots/zmp/x"),
            plot("ZMP y (m)", "/plots/zmp/y"),
            plot("control loop period (ms), live runs", "/plots/loop"),
        ])
        .into(),
        Vertical::new([
            plot_of("MWPG P, Q (m)", &["/plots/mwpg/P", "/plots/mwpg/Q"]),
            plot_of(
                "MWPG T, Tsw (s), λ",
                &["/plots/mwpg/T", "/plots/mwpg/Tsw", "/plots/mwpg/lambda"],
            ),
            plot("CP error (m)", "/plots/cp/error"),
            plot_of(
                "command F, S (m), θ (rad)",
                &[
                    "/plots/command/F_l",
                    "/plots/command/F_r",
                    "/plots/command/S_l",
                    "/plots/command/S_r",
                    "/plots/command/theta_l",
                    "/plots/command/theta_r",
                ],
            ),
            TextLogView::new("events").with_origin("/events").into(),
        ])
        .into(),
    ]))
    // Room for the views: the side panels start collapsed; time runs in seconds.
    .with_blueprint_panel(
        BlueprintPanel::new().with_state(rerun::blueprint::components::PanelState::Collapsed),
    )
    .with_selection_panel(
        SelectionPanel::new().with_state(rerun::blueprint::components::PanelState::Collapsed),
    )
    .with_time_panel(
        TimePanel::new()
            .with_timeline("sim_time")
            // Live: show the newest tick; a finished recording opens at its end.
            .with_play_state(rerun::blueprint::components::PlayState::Following),
    )
}
