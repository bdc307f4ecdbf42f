//! The default layout of a capwalk recording: nothing needs clicking (method.md §6). Left: the 3D scene
//! above the top view and its legend. Middle: CP and ZMP per axis, reference/desired against
//! measured, in the same colours in every panel (`scene::series_color`). Right: the MWPG
//! parameters (lengths, times and λ apart), the CP error, the command in force (metres and
//! radians apart) and the event log, with the most room. The loop period of live runs sits under
//! the ZMP plots.
//!
//! Not set here, because the Rust blueprint API of rerun 0.36 has no view properties: the plots'
//! visible time range (they show the whole recording; the time panel follows the newest tick)
//! and the event log's level filter (every level shows; its column header filters).

use rerun::blueprint::{
    Blueprint, BlueprintPanel, Horizontal, SelectionPanel, Spatial2DView, Spatial3DView,
    TextDocumentView, TextLogView, TimePanel, TimeSeriesView, Vertical,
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
            TextDocumentView::new("legend")
                .with_origin("/legend/top")
                .into(),
        ])
        .with_row_shares([0.46, 0.36, 0.18])
        .into(),
        Vertical::new([
            plot("CP x (m): reference green, measured blue", "/plots/cp/x"),
            plot("CP y (m): reference green, measured blue", "/plots/cp/y"),
            plot("ZMP x (m): desired orange, measured red", "/plots/zmp/x"),
            plot("ZMP y (m): desired orange, measured red", "/plots/zmp/y"),
            plot("control loop period (ms), live runs", "/plots/loop"),
        ])
        .into(),
        Vertical::new([
            plot_of("MWPG P, Q (m)", &["/plots/mwpg/P", "/plots/mwpg/Q"]),
            plot_of("MWPG T, Tsw (s)", &["/plots/mwpg/T", "/plots/mwpg/Tsw"]),
            plot_of("λ (1 = as commanded)", &["/plots/mwpg/lambda"]),
            plot("CP error (m)", "/plots/cp/error"),
            plot_of(
                "command F, S (m)",
                &[
                    "/plots/command/F_l",
                    "/plots/command/F_r",
                    "/plots/command/S_l",
                    "/plots/command/S_r",
                ],
            ),
            plot_of(
                "command θ (rad)",
                &["/plots/command/theta_l", "/plots/command/theta_r"],
            ),
            TextLogView::new("events").with_origin("/events").into(),
        ])
        // The event log gets the room it needs.
        .with_row_shares([1.0, 1.0, 0.7, 1.0, 1.0, 0.8, 3.0])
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
