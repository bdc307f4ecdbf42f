//! The default layout of a capwalk recording: nothing needs clicking (method.md §6). Left: the 3D scene
//! above the top view and its legend. Middle: CP and ZMP per axis, reference/desired against
//! measured, in the same colours in every panel (`scene::series_color`). Right: the MWPG
//! parameters (lengths, times and λ apart), the CP error, the command in force (metres and
//! radians apart) and the event log, with the most room. Under the ZMP plots: each sole's highest
//! corner above the ground (simulator truth: the swing foot's height, and a support sole that
//! tips) and the loop period of live runs.
//!
//! Two variants ([`Layout`]): a live viewer's plots show the last [`LIVE_WINDOW_S`] up to the
//! newest tick; a recording's show the whole run. Both filter the event log to what a person
//! acts on: warnings and changes ([`EVENT_LEVELS`]), not the per-step lines (the log's column
//! header shows them again).
//!
//! The layout is written here as blueprint archetypes rather than with `rerun::blueprint`'s
//! builder, because the builder of rerun 0.36 cannot set a view's properties (the plots'
//! visible time range, the log's level filter); the entities are the ones that builder writes
//! (`container/<id>`, `view/<id>` with its `ViewContents`, `viewport`, the panels).

use rerun::RecordingStream;
use rerun::blueprint::components::{
    ContainerKind, IncludedContent, PanelState, PlayState, QueryExpression, RootContainer,
    RowShare, ViewClass, VisibleTimeRange,
};
use rerun::external::re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, PanelBlueprint, TextLogRows, TimeAxis, TimePanelBlueprint, ViewBlueprint,
    ViewContents, ViewportBlueprint, VisibleTimeRanges,
};
use rerun::external::re_sdk_types::blueprint::components::{
    TimeRange as TimeRangeComponent, TimelineName,
};
use rerun::log::LogMsg;
use rerun::{AsComponents, TextLogLevel};

use super::VizError;

/// The last this many seconds of the plots show in a live viewer.
pub const LIVE_WINDOW_S: f64 = 20.0;

/// The level of a command change and of what the controller did with it (`records`): shown by
/// the event log's default filter with the warnings; the per-step lines are `INFO`.
pub const CHANGE_LEVEL: &str = "CHANGE";

/// The levels the event log shows by default.
pub const EVENT_LEVELS: [&str; 4] = [
    TextLogLevel::CRITICAL,
    TextLogLevel::ERROR,
    TextLogLevel::WARN,
    CHANGE_LEVEL,
];

/// Which variant of the layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// A live viewer: the plots follow the newest tick, [`LIVE_WINDOW_S`] wide.
    Live,
    /// A recording under review: the plots show the whole run.
    Review,
}

/// A blueprint being written: a stream of its own (the blueprint store), in memory.
struct Writer {
    rec: RecordingStream,
    storage: rerun::sink::MemorySinkStorage,
    next_id: u64,
    layout: Layout,
}

/// A view's or container's id: a UUID (the viewer parses one from the entity path), counted so
/// that a layout is the same every time.
fn uuid(n: u64) -> ([u8; 16], String) {
    let mut bytes = [0u8; 16];
    bytes[8..].copy_from_slice(&n.to_be_bytes());
    // Version 4, variant 1: a well-formed UUID.
    bytes[6] = 0x40;
    bytes[8] = (bytes[8] & 0x3f) | 0x80;
    let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    let text = format!(
        "{}-{}-{}-{}-{}",
        &hex[0..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..32]
    );
    (bytes, text)
}

fn log_err(e: impl std::fmt::Display) -> VizError {
    VizError::Log(format!("the layout: {e}"))
}

impl Writer {
    fn new(layout: Layout) -> Result<Self, VizError> {
        let (rec, storage) = rerun::RecordingStreamBuilder::new(super::APPLICATION_ID)
            .recording_id(format!("capwalk-layout-{layout:?}"))
            .blueprint()
            .memory()
            .map_err(log_err)?;
        // The viewer identifies blueprint data by this timeline.
        rec.set_time_sequence("blueprint", 0);
        Ok(Self {
            rec,
            storage,
            next_id: 1,
            layout,
        })
    }

    fn id(&mut self) -> ([u8; 16], String) {
        let id = uuid(self.next_id);
        self.next_id += 1;
        id
    }

    fn log(&self, path: &str, archetype: &dyn AsComponents) -> Result<(), VizError> {
        self.rec.log(path, archetype).map_err(log_err)
    }

    /// A view of `class` showing `contents` (queries) under `origin`, with its properties
    /// (`(archetype name, archetype)`). Returns its entity path.
    fn view(
        &mut self,
        class: &str,
        name: &str,
        origin: &str,
        contents: &[&str],
        properties: &[(&str, &dyn AsComponents)],
    ) -> Result<String, VizError> {
        let path = format!("view/{}", self.id().1);
        let query = if contents.is_empty() {
            vec![QueryExpression("$origin/**".into())]
        } else {
            contents
                .iter()
                .map(|c| QueryExpression((*c).into()))
                .collect()
        };
        self.log(&format!("{path}/ViewContents"), &ViewContents::new(query))?;
        self.log(
            &path,
            &ViewBlueprint::new(ViewClass(class.into()))
                .with_display_name(name)
                .with_space_origin(origin),
        )?;
        for (archetype, value) in properties {
            self.log(&format!("{path}/{archetype}"), *value)?;
        }
        Ok(path)
    }

    /// A time series: the whole run under review, the last [`LIVE_WINDOW_S`] live.
    fn plot(&mut self, name: &str, origin: &str, contents: &[&str]) -> Result<String, VizError> {
        let range = match self.layout {
            Layout::Review => rerun::datatypes::TimeRange::EVERYTHING,
            Layout::Live => rerun::datatypes::TimeRange {
                start: rerun::datatypes::TimeRangeBoundary::CursorRelative(
                    rerun::datatypes::TimeInt((-LIVE_WINDOW_S * 1e9) as i64),
                ),
                end: rerun::datatypes::TimeRangeBoundary::AT_CURSOR,
            },
        };
        // What is drawn (the data queried) and where the time axis looks: the same range.
        let ranges =
            VisibleTimeRanges::new([VisibleTimeRange(rerun::datatypes::VisibleTimeRange {
                timeline: "sim_time".into(),
                range,
            })]);
        let axis = TimeAxis::new().with_view_range(TimeRangeComponent(range));
        self.view(
            "TimeSeries",
            name,
            origin,
            contents,
            &[("VisibleTimeRanges", &ranges), ("TimeAxis", &axis)],
        )
    }

    /// A container of `kind` holding `children` (entity paths), with their shares.
    fn container(
        &mut self,
        kind: ContainerKind,
        children: &[String],
        row_shares: &[f32],
    ) -> Result<(String, [u8; 16]), VizError> {
        let (bytes, id) = self.id();
        let path = format!("container/{id}");
        let mut arch = ContainerBlueprint::new(kind)
            .with_contents(children.iter().map(|c| IncludedContent(c.as_str().into())));
        if !row_shares.is_empty() {
            arch = arch.with_row_shares(row_shares.iter().map(|&s| RowShare(s.into())));
        }
        self.log(&path, &arch)?;
        Ok((path, bytes))
    }
}

/// The layout as blueprint messages: the blueprint store's, ending with the command that makes it
/// the viewer's default (`make_active`: also the one in force; a browser may lay out the data it
/// has before a default arrives and keep its own).
///
/// # Errors
/// The blueprint stream could not be written.
pub fn layout_messages(
    layout: Layout,
    make_active: bool,
) -> Result<
    (
        Vec<LogMsg>,
        rerun::external::re_log_types::BlueprintActivationCommand,
    ),
    VizError,
> {
    let mut w = Writer::new(layout)?;
    let robot = w.view("3D", "robot", "/world", &[], &[])?;
    let top = w.view(
        "2D",
        "top view (x forward →, y left ↑), m",
        "/top",
        &[],
        &[],
    )?;
    let legend = w.view("TextDocument", "legend", "/legend/top", &[], &[])?;
    let (left, _) = w.container(
        ContainerKind::Vertical,
        &[robot, top, legend],
        &[0.46, 0.36, 0.18],
    )?;
    let middle = [
        w.plot(
            "CP x (m): reference green, measured blue",
            "/plots/cp/x",
            &[],
        )?,
        w.plot(
            "CP y (m): reference green, measured blue",
            "/plots/cp/y",
            &[],
        )?,
        w.plot(
            "ZMP x (m): desired orange, measured red",
            "/plots/zmp/x",
            &[],
        )?,
        w.plot(
            "ZMP y (m): desired orange, measured red",
            "/plots/zmp/y",
            &[],
        )?,
        w.plot(
            "sole lift (m), simulator: left blue, right red",
            "/plots/feet",
            &[],
        )?,
        w.plot("control loop period (ms), live runs", "/plots/loop", &[])?,
    ];
    let (middle, _) = w.container(ContainerKind::Vertical, &middle, &[])?;
    let levels = TextLogRows::new()
        .with_filter_by_log_level(EVENT_LEVELS.map(rerun::components::TextLogLevel::from));
    let right = [
        w.plot(
            "MWPG P, Q (m)",
            "/plots",
            &["/plots/mwpg/P", "/plots/mwpg/Q"],
        )?,
        w.plot(
            "MWPG T, Tsw (s)",
            "/plots",
            &["/plots/mwpg/T", "/plots/mwpg/Tsw"],
        )?,
        w.plot("λ (1 = as commanded)", "/plots", &["/plots/mwpg/lambda"])?,
        w.plot("CP error (m)", "/plots/cp/error", &[])?,
        w.plot(
            "command F, S (m)",
            "/plots",
            &[
                "/plots/command/F_l",
                "/plots/command/F_r",
                "/plots/command/S_l",
                "/plots/command/S_r",
            ],
        )?,
        w.plot(
            "command θ (rad)",
            "/plots",
            &["/plots/command/theta_l", "/plots/command/theta_r"],
        )?,
        w.view(
            "TextLog",
            "events: warnings, changes (Level header: all)",
            "/events",
            &[],
            &[("TextLogRows", &levels)],
        )?,
    ];
    // The event log gets the room it needs.
    let (right, _) = w.container(
        ContainerKind::Vertical,
        &right,
        &[1.0, 1.0, 0.7, 1.0, 1.0, 0.8, 3.0],
    )?;
    let (_, root) = w.container(ContainerKind::Horizontal, &[left, middle, right], &[])?;
    w.log(
        "viewport",
        &ViewportBlueprint::new()
            .with_root_container(RootContainer(rerun::datatypes::Uuid { bytes: root })),
    )?;
    // Room for the views: the side panels start collapsed; time runs in seconds; live, the
    // newest tick shows (a finished recording opens at its end).
    w.log(
        "blueprint_panel",
        &PanelBlueprint::new().with_state(PanelState::Collapsed),
    )?;
    w.log(
        "selection_panel",
        &PanelBlueprint::new().with_state(PanelState::Collapsed),
    )?;
    w.log(
        "time_panel",
        &TimePanelBlueprint::new()
            .with_timeline(TimelineName("sim_time".into()))
            .with_play_state(PlayState::Following),
    )?;
    let messages = w.storage.take();
    let blueprint_id = messages
        .iter()
        .find_map(|m| match m {
            LogMsg::SetStoreInfo(info) => Some(info.info.store_id.clone()),
            _ => None,
        })
        .ok_or_else(|| log_err("no store info written"))?;
    let activation = rerun::external::re_log_types::BlueprintActivationCommand {
        blueprint_id,
        make_active,
        make_default: true,
    };
    Ok((messages, activation))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The layout's entities, and the plots' visible ranges by entity.
    fn written(layout: Layout) -> (Vec<String>, Vec<rerun::datatypes::TimeRange>) {
        let (messages, activation) = layout_messages(layout, false).unwrap();
        assert!(activation.make_default && !activation.make_active);
        let mut paths = Vec::new();
        let mut ranges = Vec::new();
        for m in &messages {
            let LogMsg::ArrowMsg(store, arrow) = m else {
                continue;
            };
            assert_eq!(*store, activation.blueprint_id, "one blueprint store");
            let chunk = rerun::log::Chunk::from_arrow_msg(arrow).unwrap();
            paths.push(chunk.entity_path().to_string());
            for r in chunk.iter_component::<VisibleTimeRange>(
                VisibleTimeRanges::descriptor_ranges().component,
            ) {
                ranges.extend(r.iter().map(|v| v.0.range));
            }
        }
        (paths, ranges)
    }

    #[test]
    fn plots_follow_the_last_20_s_live_and_show_the_whole_run_under_review() {
        let (paths, live) = written(Layout::Live);
        let (_, review) = written(Layout::Review);
        // Twelve plots, each with its range; the event log with its level filter.
        assert_eq!(live.len(), 12, "{paths:?}");
        assert_eq!(review.len(), 12);
        assert!(
            review
                .iter()
                .all(|r| *r == rerun::datatypes::TimeRange::EVERYTHING)
        );
        let window = rerun::datatypes::TimeRange {
            start: rerun::datatypes::TimeRangeBoundary::CursorRelative(rerun::datatypes::TimeInt(
                -20_000_000_000,
            )),
            end: rerun::datatypes::TimeRangeBoundary::AT_CURSOR,
        };
        assert!(live.iter().all(|r| *r == window), "{live:?}");
        // The time axis looks at the same range as the data: each plot has its TimeAxis.
        assert_eq!(
            paths.iter().filter(|p| p.ends_with("/TimeAxis")).count(),
            12
        );
        assert_eq!(
            paths.iter().filter(|p| p.ends_with("/TextLogRows")).count(),
            1
        );
        // Every view and container the root holds is written, and the viewport points at it.
        for expected in [
            "/viewport",
            "/time_panel",
            "/blueprint_panel",
            "/selection_panel",
        ] {
            assert!(paths.iter().any(|p| p == expected), "{expected}: {paths:?}");
        }
        assert_eq!(
            paths
                .iter()
                .filter(|p| p.starts_with("/container/"))
                .count(),
            4
        );
    }
}
