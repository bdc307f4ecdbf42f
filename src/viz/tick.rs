//! The per-tick part of a recording: which column each series goes to, and filling them from one
//! [`Frame`] (or a held one). The loop only appends numbers here; [`super::sender`] sends them.

use nalgebra::Isometry3;

use super::columns::{ColumnId, Columns, Kind};
use super::scene::top;
use super::{Frame, HeldFrame, paths};
use crate::bus::stats::BusStats;

/// The CP and ZMP plots, one column per series.
struct PlotIds {
    cp_x_reference: ColumnId,
    cp_x_measured: ColumnId,
    cp_y_reference: ColumnId,
    cp_y_measured: ColumnId,
    cp_error: ColumnId,
    zmp_x_desired: ColumnId,
    zmp_x_measured: ColumnId,
    zmp_y_desired: ColumnId,
    zmp_y_measured: ColumnId,
    torso_height: ColumnId,
    torso_tilt: ColumnId,
    /// `[left, right]` × `[roll, pitch]`.
    sole_tilt: [[ColumnId; 2]; 2],
}

/// The series logged on change (staircases).
struct SteppedIds {
    /// P, Q, T, Tsw, λ.
    mwpg: [ColumnId; 5],
    /// In [`crate::walking::command::Command::to_array`] order.
    command: [ColumnId; 10],
    phase: ColumnId,
}

/// The points of the 3D scene.
struct PointIds {
    zmp_measured: ColumnId,
    zmp_desired: ColumnId,
    zmp_modifiable: ColumnId,
    zmp_nominal: ColumnId,
    cp_measured: ColumnId,
    cp_reference: ColumnId,
    com_nominal: ColumnId,
    com_target: ColumnId,
    com_measured: ColumnId,
    com_true: ColumnId,
}

/// The points of the top view.
struct TopIds {
    zmp_measured: ColumnId,
    zmp_desired: ColumnId,
    cp_measured: ColumnId,
    cp_reference: ColumnId,
    com_measured: ColumnId,
}

/// Every per-tick column of a recording.
pub(super) struct TickIds {
    plots: PlotIds,
    stepped: SteppedIds,
    points: PointIds,
    top: TopIds,
    loop_period: ColumnId,
    /// In [`paths::SOLE_LIFT`] order.
    sole_lift: [ColumnId; 2],
    /// In [`paths::BUS`] order.
    bus: [ColumnId; 7],
    /// In the model's link order.
    links: Vec<ColumnId>,
}

impl TickIds {
    /// The columns of every series, and of each link's transform (`link_paths`, model order).
    pub(super) fn new(c: &mut Columns, link_paths: &[String]) -> Self {
        let mut scalar = |p: &str| c.add(p, Kind::Scalar);
        let plots = PlotIds {
            cp_x_reference: scalar(paths::CP_X_REFERENCE),
            cp_x_measured: scalar(paths::CP_X_MEASURED),
            cp_y_reference: scalar(paths::CP_Y_REFERENCE),
            cp_y_measured: scalar(paths::CP_Y_MEASURED),
            cp_error: scalar(paths::CP_ERROR),
            zmp_x_desired: scalar(paths::ZMP_X_DESIRED),
            zmp_x_measured: scalar(paths::ZMP_X_MEASURED),
            zmp_y_desired: scalar(paths::ZMP_Y_DESIRED),
            zmp_y_measured: scalar(paths::ZMP_Y_MEASURED),
            torso_height: scalar(paths::TORSO_HEIGHT),
            torso_tilt: scalar(paths::TORSO_TILT),
            sole_tilt: [
                [scalar(paths::SOLE_TILT[0]), scalar(paths::SOLE_TILT[1])],
                [scalar(paths::SOLE_TILT[2]), scalar(paths::SOLE_TILT[3])],
            ],
        };
        let stepped = SteppedIds {
            mwpg: [
                paths::MWPG_P,
                paths::MWPG_Q,
                paths::MWPG_T,
                paths::MWPG_TSW,
                paths::MWPG_LAMBDA,
            ]
            .map(&mut scalar),
            command: paths::COMMAND.map(&mut scalar),
            phase: scalar(paths::PHASE),
        };
        let loop_period = scalar(paths::LOOP_PERIOD);
        let sole_lift = paths::SOLE_LIFT.map(&mut scalar);
        let bus = paths::BUS.map(&mut scalar);
        let mut point = |p: &str| c.add(p, Kind::Point3);
        let points = PointIds {
            zmp_measured: point(paths::ZMP_MEASURED),
            zmp_desired: point(paths::ZMP_DESIRED),
            zmp_modifiable: point(paths::ZMP_MODIFIABLE),
            zmp_nominal: point(paths::ZMP_NOMINAL),
            cp_measured: point(paths::CP_MEASURED),
            cp_reference: point(paths::CP_REFERENCE),
            com_nominal: point(paths::COM_NOMINAL),
            com_target: point(paths::COM_TARGET),
            com_measured: point(paths::COM_MEASURED),
            com_true: point(paths::COM_TRUE),
        };
        let mut point2 = |p: &str| c.add(p, Kind::Point2);
        let top = TopIds {
            zmp_measured: point2(paths::TOP_ZMP_MEASURED),
            zmp_desired: point2(paths::TOP_ZMP_DESIRED),
            cp_measured: point2(paths::TOP_CP_MEASURED),
            cp_reference: point2(paths::TOP_CP_REFERENCE),
            com_measured: point2(paths::TOP_COM_MEASURED),
        };
        let links = link_paths
            .iter()
            .map(|p| c.add(p, Kind::Transform))
            .collect();
        Self {
            plots,
            stepped,
            points,
            top,
            loop_period,
            sole_lift,
            bus,
            links,
        }
    }
}

/// A scalar logged when it changes (its series is drawn `StepAfter`: a staircase, never a ramp
/// between two changes), and once more at the end so that the line reaches it.
#[derive(Debug, Clone, Copy, Default)]
struct Stepped {
    last: Option<(f64, i64, f64)>,
}

impl Stepped {
    fn update(&mut self, c: &mut Columns, id: ColumnId, t: f64, tick: i64, v: f64) {
        if self.last.is_none_or(|(_, _, old)| (old - v).abs() > 1e-12) {
            c.scalar(id, t, tick, v);
        }
        self.last = Some((t, tick, v));
    }

    /// The value at its last time.
    fn close(&mut self, c: &mut Columns, id: ColumnId) {
        if let Some((t, tick, v)) = self.last.take() {
            c.scalar(id, t, tick, v);
        }
    }
}

/// What was last logged of the series logged on change.
#[derive(Default)]
pub(super) struct SteppedState {
    /// P, Q, T, Tsw, λ.
    mwpg: [Stepped; 5],
    command: [Stepped; 10],
    phase: Stepped,
}

impl SteppedState {
    /// Logs every staircase's last value at its time, so that each line reaches its end.
    pub(super) fn close(&mut self, c: &mut Columns, ids: &TickIds) {
        for (st, id) in self.mwpg.iter_mut().zip(&ids.stepped.mwpg) {
            st.close(c, *id);
        }
        for (st, id) in self.command.iter_mut().zip(&ids.stepped.command) {
            st.close(c, *id);
        }
        self.phase.close(c, ids.stepped.phase);
    }
}

fn log_bus(c: &mut Columns, ids: &[ColumnId; 7], t: f64, tick: i64, b: &BusStats) {
    let values = [
        b.tick_bytes as f64,
        b.tick_us,
        b.timeouts as f64,
        b.checksum_errors as f64,
        b.error_reports as f64,
        b.retries as f64,
        b.lost as f64,
    ];
    for (id, v) in ids.iter().zip(values) {
        c.scalar(*id, t, tick, v);
    }
}

fn log_links(c: &mut Columns, ids: &[ColumnId], t: f64, tick: i64, links: &[Isometry3<f64>]) {
    for (id, pose) in ids.iter().zip(links) {
        let p = pose.translation.vector;
        let q = pose.rotation.coords;
        c.transform(*id, t, tick, [p.x, p.y, p.z], [q.x, q.y, q.z, q.w]);
    }
}

/// Appends one tick: every plot; the staircases that changed; every `robot_every` ticks the
/// 3D points, the top view and the link transforms.
pub(super) fn fill(
    c: &mut Columns,
    ids: &TickIds,
    stepped: &mut SteppedState,
    frame: &Frame<'_>,
    robot_every: u32,
) {
    let out = frame.out;
    let (t, tick) = (out.t_s, out.tick as i64);
    let est = frame.estimate;
    let n = &out.nominal;
    let (r, m) = (n.reference_cp, frame.measurement.cp);
    let p = &ids.plots;
    c.scalar(p.cp_x_reference, t, tick, r[0]);
    c.scalar(p.cp_x_measured, t, tick, m[0]);
    c.scalar(p.cp_y_reference, t, tick, r[1]);
    c.scalar(p.cp_y_measured, t, tick, m[1]);
    c.scalar(p.cp_error, t, tick, (r[0] - m[0]).hypot(r[1] - m[1]));
    c.scalar(p.zmp_x_desired, t, tick, out.desired_zmp[0]);
    c.scalar(p.zmp_y_desired, t, tick, out.desired_zmp[1]);
    if let Some(z) = frame.measurement.zmp {
        c.scalar(p.zmp_x_measured, t, tick, z[0]);
        c.scalar(p.zmp_y_measured, t, tick, z[1]);
    }
    c.scalar(p.torso_height, t, tick, est.torso_height_m);
    c.scalar(p.torso_tilt, t, tick, est.torso_tilt_rad);
    for (tilt, [roll, pitch]) in out.sole_tilt.iter().zip(p.sole_tilt) {
        c.scalar(roll, t, tick, tilt.roll);
        c.scalar(pitch, t, tick, tilt.pitch);
    }
    let s = &ids.stepped;
    if let Some(plan) = out.plan {
        let values = [plan.p, plan.q, plan.duration_s, plan.switch_s];
        for ((st, id), v) in stepped.mwpg.iter_mut().zip(s.mwpg).zip(values) {
            st.update(c, id, t, tick, v);
        }
    }
    stepped.mwpg[4].update(c, s.mwpg[4], t, tick, out.lambda);
    stepped
        .phase
        .update(c, s.phase, t, tick, paths::phase_code(out.phase));
    for (i, v) in out.applied.to_array().into_iter().enumerate() {
        stepped.command[i].update(c, s.command[i], t, tick, v);
    }
    if let Some(period) = frame.loop_period_s {
        c.scalar(ids.loop_period, t, tick, 1e3 * period);
    }
    if let Some(lift) = frame.true_sole_lift {
        for (id, h) in ids.sole_lift.iter().zip(lift) {
            c.scalar(*id, t, tick, h);
        }
    }
    if let Some(b) = &frame.bus {
        log_bus(c, &ids.bus, t, tick, b);
    }
    if out.tick.is_multiple_of(u64::from(robot_every)) {
        let ground = |p: [f64; 2]| [p[0], p[1], 0.0];
        let zc = out.target_com[2];
        let (pt, tp) = (&ids.points, &ids.top);
        let top2 = |p: [f64; 2]| top(p).map(f64::from);
        if let Some(z) = frame.measurement.zmp {
            c.point3(pt.zmp_measured, t, tick, ground(z));
            c.point2(tp.zmp_measured, t, tick, top2(z));
        }
        c.point3(pt.zmp_desired, t, tick, ground(out.desired_zmp));
        c.point3(pt.zmp_modifiable, t, tick, ground(n.modifiable_zmp));
        c.point3(pt.zmp_nominal, t, tick, ground(n.zmp));
        c.point3(pt.cp_measured, t, tick, ground(frame.measurement.cp));
        c.point3(pt.cp_reference, t, tick, ground(n.reference_cp));
        c.point3(pt.com_nominal, t, tick, [n.com[0], n.com[1], zc]);
        c.point3(pt.com_target, t, tick, out.target_com);
        c.point3(pt.com_measured, t, tick, est.com);
        if let Some(com) = frame.true_com {
            c.point3(pt.com_true, t, tick, com);
        }
        c.point2(tp.zmp_desired, t, tick, top2(out.desired_zmp));
        c.point2(tp.cp_measured, t, tick, top2(frame.measurement.cp));
        c.point2(tp.cp_reference, t, tick, top2(n.reference_cp));
        c.point2(tp.com_measured, t, tick, top2([est.com[0], est.com[1]]));
        if let Some(links) = frame.links {
            log_links(c, &ids.links, t, tick, links);
        }
    }
}

/// Appends a held tick (e-stop, a fault): the torso, the loop period, the bus and, every
/// `robot_every` ticks, the link transforms.
pub(super) fn fill_held(c: &mut Columns, ids: &TickIds, held: &HeldFrame<'_>, robot_every: u32) {
    let (t, tick) = (held.t_s, held.tick as i64);
    c.scalar(
        ids.plots.torso_height,
        t,
        tick,
        held.estimate.torso_height_m,
    );
    c.scalar(ids.plots.torso_tilt, t, tick, held.estimate.torso_tilt_rad);
    if let Some(p) = held.loop_period_s {
        c.scalar(ids.loop_period, t, tick, 1e3 * p);
    }
    if let Some(b) = &held.bus {
        log_bus(c, &ids.bus, t, tick, b);
    }
    if let Some(links) = held.links
        && held.tick.is_multiple_of(u64::from(robot_every))
    {
        log_links(c, &ids.links, t, tick, links);
    }
}
