//! Emulator tests: the device semantics through the pure state machine, the faults and their
//! text form, and a host session over a real pseudo-terminal.

use std::io::{Read, Write};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use proptest::prelude::*;
use serialport::{SerialPort, TTYPort};

use super::*;
use crate::bus::cycle::{ServoCommand, dxl_power, goal_sync_write, sensor_bulk_read};
use crate::bus::decoder::Decoder;
use crate::bus::protocol::{BulkReadItem, SyncWrite, instruction};
use crate::bus::table::Cm730Block;
use crate::rng::XorShift64;

fn status(reply: &Reply) -> StatusPacket {
    let mut d = Decoder::new();
    d.push(&reply.bytes);
    StatusPacket::from(d.pull().unwrap().unwrap())
}

fn statuses(replies: &[Reply]) -> Vec<StatusPacket> {
    replies.iter().map(status).collect()
}

fn powered() -> Emulator {
    let mut e = Emulator::new(EmulatorOptions::default());
    assert_eq!(e.handle(&dxl_power(true)).len(), 1);
    e
}

fn read(e: &mut Emulator, id: u8, address: u8, length: u8) -> StatusPacket {
    let r = e.handle(&Instruction::Read {
        id,
        address,
        length,
    });
    assert_eq!(r.len(), 1, "READ of {id} answered {} times", r.len());
    status(&r[0])
}

fn write(e: &mut Emulator, id: u8, address: u8, data: &[u8]) -> Vec<Reply> {
    e.handle(&Instruction::Write {
        id,
        address,
        data: data.to_vec(),
    })
}

fn commands(goal: impl Fn(JointId) -> u16) -> Joints<Option<ServoCommand>> {
    Joints::from_fn(|j| {
        Some(ServoCommand {
            goal_ticks: goal(j),
            p_gain: 32,
            i_gain: 0,
            d_gain: 4,
        })
    })
}

fn u16_of(s: &StatusPacket) -> u16 {
    u16::from_le_bytes([s.params[0], s.params[1]])
}

// ---- device semantics ----

#[test]
fn only_the_cm730_answers_until_dynamixel_power_is_on() {
    let mut e = Emulator::new(EmulatorOptions::default());
    assert!(!e.dxl_power());
    assert!(e.handle(&Instruction::Ping { id: 1 }).is_empty());
    assert!(e.handle(&Instruction::Ping { id: 112 }).is_empty());
    let r = e.handle(&Instruction::Ping { id: 200 });
    assert_eq!(
        statuses(&r),
        [StatusPacket {
            id: 200,
            error: ErrorBits::empty(),
            params: vec![]
        }]
    );
    let r = e.handle(&dxl_power(true));
    assert_eq!(status(&r[0]).error, ErrorBits::empty());
    assert!(e.dxl_power());
    for id in (1..=20).chain([111, 112]) {
        let r = e.handle(&Instruction::Ping { id });
        assert_eq!(r.len(), 1, "ID {id}");
        assert_eq!(status(&r[0]).id, id);
    }
    // Nobody else is on the bus, and a broadcast PING is never answered.
    assert!(e.handle(&Instruction::Ping { id: 21 }).is_empty());
    assert!(e.handle(&Instruction::Ping { id: 0xFE }).is_empty());
}

#[test]
fn devices_report_their_models_and_ids() {
    let mut e = powered();
    assert_eq!(u16_of(&read(&mut e, 5, 0, 2)), 29);
    assert_eq!(u16_of(&read(&mut e, 200, 0, 2)), 0x7300);
    assert_eq!(u16_of(&read(&mut e, 111, 0, 2)), 0x0154);
    assert_eq!(read(&mut e, 112, 3, 1).params, [112]);
    assert_eq!(read(&mut e, 17, 3, 3).params, [17, 1, 0]); // ID, 1 Mbps, return delay 0
    assert_eq!(u16_of(&read(&mut e, 1, 36, 2)), 2048);
    assert_eq!(read(&mut e, 1, 28, 1).params, [32]); // P gain default
}

#[test]
fn reads_and_writes_outside_the_rules_get_range() {
    let mut e = powered();
    let past = read(&mut e, 1, 73, 2);
    assert_eq!((past.error, past.params.len()), (ErrorBits::RANGE, 0));
    assert_eq!(read(&mut e, 1, 73, 1).error, ErrorBits::empty());
    assert_eq!(read(&mut e, 1, 10, 0).error, ErrorBits::RANGE);
    assert_eq!(read(&mut e, 200, 80, 1).error, ErrorBits::empty());
    assert_eq!(read(&mut e, 200, 81, 1).error, ErrorBits::RANGE);
    // Read-only present position, goal above 4095, torque enable 2: refused whole.
    for (address, data) in [(36, &[0u8, 0][..]), (30, &[0x00, 0x10]), (24, &[2])] {
        let r = write(&mut e, 1, address, data);
        assert_eq!(status(&r[0]).error, ErrorBits::RANGE, "address {address}");
    }
    // A write spanning D, I, P, a valid goal and read-only nothing: accepted.
    let r = write(&mut e, 1, 26, &[1, 2, 3, 0xAA, 0x00, 0x04]);
    assert_eq!(status(&r[0]).error, ErrorBits::empty());
    let s = e.servo(JointId::RShoulderPitch);
    assert_eq!(
        (s.d_gain, s.i_gain, s.p_gain, s.goal_ticks),
        (1, 2, 3, 1024)
    );
    // The reserved byte 29 was not stored.
    assert_eq!(read(&mut e, 1, 29, 1).params, [0]);
    // Goal writes partly refused leave the goal as it was.
    let r = write(
        &mut e,
        1,
        30,
        &[0x00, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00],
    );
    assert_eq!(status(&r[0]).error, ErrorBits::RANGE);
    assert_eq!(e.servo(JointId::RShoulderPitch).goal_ticks, 1024);
    // The fixed wiring: ID and baud are read-only.
    let r = write(&mut e, 3, 3, &[7]);
    assert_eq!(status(&r[0]).error, ErrorBits::RANGE);
}

#[test]
fn unknown_instructions_and_bad_checksums_get_their_error_bits() {
    let mut e = powered();
    let r = e.handle_frame(&Frame {
        id: 4,
        code: 0x07,
        params: vec![],
    });
    assert_eq!(status(&r[0]).error, ErrorBits::INSTRUCTION);
    let r = e.handle_frame(&Frame {
        id: 4,
        code: instruction::READ,
        params: vec![36],
    });
    assert_eq!(status(&r[0]).error, ErrorBits::INSTRUCTION);
    let mut bytes = Instruction::Ping { id: 6 }.encode().unwrap();
    *bytes.last_mut().unwrap() ^= 0x55;
    let mut d = Decoder::new();
    d.push(&bytes);
    let r = e.handle_decoded(&d.pull().unwrap());
    assert_eq!(statuses(&r)[0].error, ErrorBits::CHECKSUM);
    assert_eq!(statuses(&r)[0].id, 6);
    // Not for an absent device, nor for a broadcast.
    assert!(
        e.handle_frame(&Frame {
            id: 0xFE,
            code: 0x07,
            params: vec![]
        })
        .is_empty()
    );
    assert_eq!(e.stats().bad_packets, 4);
}

#[test]
fn sync_write_is_recorded_and_never_answered() {
    let mut e = powered();
    let cmds = commands(|j| 1500 + u16::from(j.dynamixel_id()));
    assert!(e.handle(&goal_sync_write(&cmds)).is_empty());
    assert_eq!(e.sync_writes_received(), 1);
    let goals = e.goal_ticks();
    for j in JointId::ALL {
        assert_eq!(goals[j], 1500 + u16::from(j.dynamixel_id()));
        let s = e.servo(j);
        assert_eq!((s.p_gain, s.i_gain, s.d_gain), (32, 0, 4));
        // Torque is off: the servo does not move.
        assert_eq!(s.present_ticks, 2048);
        assert!(!s.torque_enabled);
    }
    // Broadcast torque on: still no answer, and the instant model puts every servo at its goal.
    assert!(write(&mut e, 0xFE, 24, &[1]).is_empty());
    assert_eq!(e.present_ticks(), goals);
    let again = commands(|_| 3000);
    e.handle(&goal_sync_write(&again));
    assert_eq!(e.present_ticks(), Joints::splat(3000));
    assert_eq!(e.sync_writes_received(), 2);
}

#[test]
fn external_servo_model_moves_only_through_the_host_api() {
    let mut e = Emulator::new(EmulatorOptions {
        servo_model: ServoModel::External,
        ..EmulatorOptions::default()
    });
    e.handle(&dxl_power(true));
    write(&mut e, 0xFE, 24, &[1]);
    e.handle(&goal_sync_write(&commands(|_| 1000)));
    assert_eq!(e.present_ticks(), Joints::splat(2048));
    e.set_present_positions(&Joints::splat(5000));
    assert_eq!(e.present_ticks(), Joints::splat(4095));
    assert_eq!(u16_of(&read(&mut e, 9, 36, 2)), 4095);
}

#[test]
fn bulk_read_answers_in_order_with_what_the_host_set() {
    let mut e = powered();
    let frame = SensorFrame {
        encoders: Joints::from_fn(|j| 100 * u16::from(j.dynamixel_id())),
        fsr: [[100, 200, 300, 400], [5000, 0, 7, 65535]],
        gyro: [500, 510, 530],
        accel: [400, 600, 2000],
    };
    e.set_sensors(&frame);
    e.set_buttons(0b01);
    let s = statuses(&e.handle(&sensor_bulk_read()));
    assert_eq!(s.iter().map(|s| s.id).collect::<Vec<_>>(), [200, 112, 111]);
    assert!(s.iter().all(|s| s.error.is_empty()));
    let cm = Cm730Block::from_bytes(&s[0].params).unwrap();
    assert_eq!(cm.gyro, frame.gyro);
    assert_eq!(cm.accel, [400, 600, 1023]); // 10-bit
    assert!(cm.dxl_power);
    assert_eq!((cm.buttons, cm.voltage_decivolts), (1, 120));
    let left = FsrBlock::from_bytes(&s[1].params).unwrap();
    let right = FsrBlock::from_bytes(&s[2].params).unwrap();
    assert_eq!(left.to_foot(Side::Left), frame.fsr[0]);
    assert_eq!(right.to_foot(Side::Right), frame.fsr[1]);
    assert_ne!(left.x, fsr::NO_LOAD);
    // What the emulator says it reports is what the bulk read decodes to.
    let back = e.sensors();
    assert_eq!(back.fsr, frame.fsr);
    assert_eq!(back.gyro, frame.gyro);
    assert_eq!(back.encoders, frame.encoders);
    assert_eq!(e.stats().bulk_reads, 1);
}

#[test]
fn power_off_silences_the_dynamixel_ports_and_power_on_boots_them() {
    let mut e = powered();
    write(&mut e, 0xFE, 24, &[1]);
    e.handle(&goal_sync_write(&commands(|_| 1234)));
    assert_eq!(e.present_ticks(), Joints::splat(1234));
    e.handle(&dxl_power(false));
    assert!(!e.dxl_power());
    assert!(e.handle(&Instruction::Ping { id: 3 }).is_empty());
    let s = statuses(&e.handle(&sensor_bulk_read()));
    assert_eq!(s.len(), 1);
    assert_eq!(s[0].id, 200);
    // A SYNC_WRITE to unpowered servos is lost.
    e.handle(&goal_sync_write(&commands(|_| 99)));
    e.handle(&dxl_power(true));
    let s = e.servo(JointId::LKnee);
    assert!(!s.torque_enabled);
    assert_eq!((s.goal_ticks, s.present_ticks, s.d_gain), (1234, 1234, 0));
}

#[test]
fn reg_write_waits_for_action() {
    let mut e = powered();
    let r = e.handle(&Instruction::RegWrite {
        id: 2,
        address: 30,
        data: vec![0x00, 0x02],
    });
    assert_eq!(status(&r[0]).error, ErrorBits::empty());
    assert_eq!(e.servo(JointId::LShoulderPitch).goal_ticks, 2048);
    assert_eq!(read(&mut e, 2, 44, 1).params, [1]);
    assert!(e.handle(&Instruction::Action { id: 0xFE }).is_empty());
    assert_eq!(e.servo(JointId::LShoulderPitch).goal_ticks, 512);
    assert_eq!(read(&mut e, 2, 44, 1).params, [0]);
    // ACTION without a REG_WRITE.
    let r = e.handle(&Instruction::Action { id: 2 });
    assert_eq!(status(&r[0]).error, ErrorBits::INSTRUCTION);
    // RESET restores the factory table (ID kept).
    write(&mut e, 2, 28, &[100]);
    e.handle(&Instruction::Reset { id: 2 });
    assert_eq!(read(&mut e, 2, 28, 1).params, [32]);
    assert_eq!(read(&mut e, 2, 3, 1).params, [2]);
}

#[test]
fn status_return_level_and_return_delay_are_obeyed() {
    let mut e = powered();
    assert_eq!(write(&mut e, 7, 16, &[1]).len(), 1);
    assert!(write(&mut e, 7, 25, &[1]).is_empty());
    assert_eq!(read(&mut e, 7, 25, 1).params, [1]);
    write(&mut e, 7, 16, &[0]);
    assert_eq!(e.handle(&Instruction::Ping { id: 7 }).len(), 1);
    assert!(
        e.handle(&Instruction::Read {
            id: 7,
            address: 0,
            length: 1
        })
        .is_empty()
    );
    write(&mut e, 200, 5, &[25]);
    assert_eq!(
        e.handle(&Instruction::Ping { id: 200 })[0].return_delay_us,
        50
    );
}

// ---- faults ----

#[test]
fn the_example_fault_spec_parses_and_prints_back() {
    let f: Faults = "timeout:0.01, checksum:0.01,overload@5:2.0,fsr_dead@112:3.0,unplug:10.0"
        .parse()
        .unwrap();
    assert_eq!(f.timeout_probability, 0.01);
    assert_eq!(f.checksum_probability, 0.01);
    assert_eq!(
        f.errors,
        [ErrorFault {
            id: 5,
            error: ErrorBits::OVERLOAD,
            from_s: 2.0
        }]
    );
    assert_eq!(
        f.dead,
        [DeadFault {
            id: 112,
            from_s: 3.0
        }]
    );
    assert_eq!(f.unplug_at_s, Some(10.0));
    let text = f.to_string();
    assert_eq!(
        text,
        "timeout:0.01,checksum:0.01,overload@5:2,dead@112:3,unplug:10"
    );
    assert_eq!(Faults::parse(&text).unwrap(), f);
    let more = Faults::parse("overheating@200:0.5,voltage@20:1,dead@3:0").unwrap();
    assert_eq!(Faults::parse(&more.to_string()).unwrap(), more);
    assert!(Faults::parse("").unwrap().is_empty());
    assert!(Faults::parse(" none ").unwrap().is_empty());
    assert_eq!(Faults::none().to_string(), "none");
}

#[test]
fn malformed_fault_specs_name_the_bad_item() {
    for (spec, item, reason) in [
        (
            "timeout:0.1,overload@x:2",
            "overload@x:2",
            "`x` is not a device ID",
        ),
        ("timeout:2", "timeout:2", "probability 2 is outside 0..=1"),
        (
            "checksum:nan",
            "checksum:nan",
            "`nan` is not a finite probability",
        ),
        ("unplug:-1", "unplug:-1", "time -1 s is negative"),
        ("dead@42:1", "dead@42:1", "no device with ID 42"),
        ("fsr_dead@5:1", "fsr_dead@5:1", "ID 5 is not an FSR board"),
        (
            "timeout:0.1,timeout:0.2",
            "timeout:0.2",
            "timeout given twice",
        ),
        (
            "timeout@3:0.1",
            "timeout@3:0.1",
            "`timeout` takes no device",
        ),
        ("overload:1", "overload:1", "`overload` needs a device"),
        ("jam@3:1", "jam@3:1", "unknown fault `jam`"),
        ("unplug", "unplug", "expected `name:value`"),
        ("dead@3:1,dead@3:2", "dead@3:2", "already dead"),
    ] {
        let e = Faults::parse(spec).unwrap_err();
        assert_eq!(e.item, item, "{spec}");
        assert!(e.reason.contains(reason), "{spec}: {}", e.reason);
        assert!(e.to_string().starts_with(&format!("fault `{item}`: ")));
    }
}

fn with_faults(spec: &str) -> Emulator {
    let mut e = Emulator::new(EmulatorOptions {
        faults: spec.parse().unwrap(),
        tick_period_s: Some(0.01),
        ..EmulatorOptions::default()
    });
    e.handle(&dxl_power(true));
    e
}

#[test]
fn a_dead_fsr_board_stops_answering_at_its_time() {
    let mut e = with_faults("fsr_dead@112:0.045");
    let ids = |e: &mut Emulator| {
        statuses(&e.handle(&sensor_bulk_read()))
            .iter()
            .map(|s| s.id)
            .collect::<Vec<_>>()
    };
    for _ in 0..4 {
        e.handle(&goal_sync_write(&commands(|_| 2048)));
    }
    assert!((e.time_s() - 0.04).abs() < 1e-12);
    assert_eq!(ids(&mut e), [200, 112, 111]);
    e.handle(&goal_sync_write(&commands(|_| 2048)));
    // 111 waits for 112's status, which never comes (module doc).
    assert_eq!(ids(&mut e), [200]);
    assert!(e.handle(&Instruction::Ping { id: 112 }).is_empty());
    assert_eq!(e.handle(&Instruction::Ping { id: 111 }).len(), 1);
}

#[test]
fn an_overloaded_servo_reports_it_and_drops_torque() {
    let mut e = with_faults("overload@5:1.0");
    write(&mut e, 0xFE, 24, &[1]);
    let ping = |e: &mut Emulator| status(&e.handle(&Instruction::Ping { id: 5 })[0]).error;
    assert_eq!(ping(&mut e), ErrorBits::empty());
    e.advance(1.0);
    assert_eq!(ping(&mut e), ErrorBits::OVERLOAD);
    assert!(!e.servo(JointId::RElbow).torque_enabled);
    assert!(e.servo(JointId::LElbow).torque_enabled);
    // Its next goal is stored but not reached.
    e.handle(&goal_sync_write(&commands(|_| 100)));
    assert_eq!(e.servo(JointId::RElbow).present_ticks, 2048);
    assert_eq!(e.servo(JointId::LElbow).present_ticks, 100);
    // Input voltage is not in SHUTDOWN by default: reported only.
    let mut v = with_faults("voltage@6:0");
    write(&mut v, 6, 24, &[1]);
    let r = write(&mut v, 6, 25, &[1]);
    assert_eq!(status(&r[0]).error, ErrorBits::INPUT_VOLTAGE);
    assert!(v.servo(JointId::LElbow).torque_enabled);
}

#[test]
fn unplugging_silences_everything() {
    let mut e = with_faults("unplug:0.02");
    e.handle(&goal_sync_write(&commands(|_| 2048)));
    assert!(!e.is_unplugged());
    assert_eq!(e.handle(&Instruction::Ping { id: 200 }).len(), 1);
    e.handle(&goal_sync_write(&commands(|_| 2048)));
    assert!(e.is_unplugged());
    assert!(e.handle(&Instruction::Ping { id: 200 }).is_empty());
    assert!(e.handle(&sensor_bulk_read()).is_empty());
}

#[test]
fn random_faults_drop_and_corrupt_answers_reproducibly() {
    let mut all_lost = with_faults("timeout:1");
    let before = all_lost.stats().dropped;
    assert!(all_lost.handle(&sensor_bulk_read()).is_empty());
    // The CM-730's answer is dropped: the FSR boards behind it never answer.
    assert_eq!(all_lost.stats().dropped - before, 1);
    let mut corrupt = with_faults("checksum:1");
    let replies = corrupt.handle(&sensor_bulk_read());
    assert_eq!(replies.len(), 3);
    for r in &replies {
        let mut d = Decoder::new();
        d.push(&r.bytes);
        assert!(matches!(
            d.pull(),
            Some(Err(DecodeError::Checksum { id, .. })) if id == r.id
        ));
    }
    let run = |seed| {
        let mut e = Emulator::new(EmulatorOptions {
            faults: "timeout:0.5".parse().unwrap(),
            seed,
            ..EmulatorOptions::default()
        });
        (0..64)
            .map(|_| e.handle(&Instruction::Ping { id: 200 }).len())
            .collect::<Vec<_>>()
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
    let answered = run(7).iter().sum::<usize>();
    assert!((16..=48).contains(&answered), "{answered} of 64");
}

#[test]
fn xorshift_is_deterministic_and_uniform_enough() {
    let mut a = XorShift64::new(0);
    let mut b = XorShift64::new(0);
    let xs: Vec<f64> = (0..1000).map(|_| a.next_f64()).collect();
    assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
    assert_eq!(xs, (0..1000).map(|_| b.next_f64()).collect::<Vec<_>>());
    let mean = xs.iter().sum::<f64>() / 1000.0;
    assert!((mean - 0.5).abs() < 0.05, "{mean}");
    let mut c = XorShift64::new(1);
    assert!(!c.chance(0.0) && c.chance(1.0));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn the_emulator_survives_any_byte_stream(
        bytes in prop::collection::vec(any::<u8>(), 0..2000),
        power_on_first in any::<bool>(),
    ) {
        let mut e = Emulator::new(EmulatorOptions {
            faults: "checksum:0.1,timeout:0.1".parse().unwrap(),
            ..EmulatorOptions::default()
        });
        if power_on_first {
            e.handle(&dxl_power(true));
        }
        let mut d = Decoder::new();
        for c in bytes.chunks(300) {
            d.push(c);
            while let Some(decoded) = d.pull() {
                for r in e.handle_decoded(&decoded) {
                    prop_assert!(r.bytes.len() >= 6 && r.bytes[..2] == [0xFF, 0xFF]);
                }
            }
        }
    }
}

// ---- over a pseudo-terminal ----

const ANSWER_WAIT: Duration = Duration::from_millis(500);

/// Writes `request` and reads until `expected` packets arrived or `wait` passed.
fn exchange(
    host: &mut TTYPort,
    request: &Instruction,
    expected: usize,
    wait: Duration,
) -> (Vec<StatusPacket>, Duration) {
    let start = Instant::now();
    host.write_all(&request.encode().unwrap()).unwrap();
    let mut d = Decoder::new();
    let mut got = Vec::new();
    let mut buf = [0u8; 256];
    while got.len() < expected && start.elapsed() < wait {
        match host.read(&mut buf) {
            Ok(n) => {
                d.push(&buf[..n]);
                while let Some(r) = d.pull() {
                    got.push(StatusPacket::from(r.unwrap()));
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(e) => panic!("host read: {e}"),
        }
    }
    (got, start.elapsed())
}

#[test]
fn a_host_drives_the_emulator_over_a_pty() {
    let (master, mut host) = TTYPort::pair().unwrap();
    host.set_timeout(Duration::from_millis(20)).unwrap();
    let emu = EmulatorThread::spawn(
        master,
        Emulator::new(EmulatorOptions::default()),
        ServeOptions::default(),
    )
    .unwrap();

    // Before power-on a servo does not answer.
    let (s, _) = exchange(
        &mut host,
        &Instruction::Ping { id: 1 },
        1,
        Duration::from_millis(60),
    );
    assert!(s.is_empty());
    let (s, rtt) = exchange(&mut host, &Instruction::Ping { id: 200 }, 1, ANSWER_WAIT);
    assert_eq!(s.len(), 1);
    assert_eq!(s[0].id, 200);
    assert!(rtt >= Duration::from_micros(120), "{rtt:?}");

    let (s, _) = exchange(&mut host, &dxl_power(true), 1, ANSWER_WAIT);
    assert_eq!(
        s,
        [StatusPacket {
            id: 200,
            error: ErrorBits::empty(),
            params: vec![]
        }]
    );

    let present = Instruction::Read {
        id: 13,
        address: mx28::PRESENT_POSITION,
        length: 2,
    };
    let (s, _) = exchange(&mut host, &present, 1, ANSWER_WAIT);
    assert_eq!(s.len(), 1);
    assert_eq!((s[0].id, u16_of(&s[0])), (13, 2048));

    let goals = commands(|j| 2048 + 7 * u16::from(j.dynamixel_id()));
    let (s, _) = exchange(
        &mut host,
        &goal_sync_write(&goals),
        1,
        Duration::from_millis(60),
    );
    assert!(s.is_empty(), "SYNC_WRITE answered: {s:?}");

    let (s, rtt) = exchange(&mut host, &sensor_bulk_read(), 3, ANSWER_WAIT);
    assert_eq!(s.iter().map(|s| s.id).collect::<Vec<_>>(), [200, 112, 111]);
    assert_eq!(
        s.iter().map(|s| s.params.len()).collect::<Vec<_>>(),
        [30, 10, 10]
    );
    assert!(Cm730Block::from_bytes(&s[0].params).unwrap().dxl_power);
    // 16 request bytes and 68 answer bytes at 10 µs each.
    assert!(rtt >= Duration::from_micros(840), "{rtt:?}");

    let (recorded, count) = emu.with_emulator(|e| (e.goal_ticks(), e.sync_writes_received()));
    assert_eq!(count, 1);
    for j in JointId::ALL {
        assert_eq!(recorded[j], 2048 + 7 * u16::from(j.dynamixel_id()));
    }
    assert_eq!(emu.stop().unwrap(), ServeEnd::Stopped);
}

#[test]
fn pulling_the_cable_hangs_up_the_host_side() {
    let (master, mut host) = TTYPort::pair().unwrap();
    host.set_timeout(Duration::from_millis(20)).unwrap();
    let emu = EmulatorThread::spawn(
        master,
        Emulator::new(EmulatorOptions {
            faults: "unplug:0.016".parse().unwrap(),
            tick_period_s: Some(0.008),
            ..EmulatorOptions::default()
        }),
        ServeOptions::default(),
    )
    .unwrap();
    let tick = goal_sync_write(&commands(|_| 2048));
    let (s, _) = exchange(&mut host, &Instruction::Ping { id: 200 }, 1, ANSWER_WAIT);
    assert_eq!(s.len(), 1);
    host.write_all(&tick.encode().unwrap()).unwrap();
    host.write_all(&tick.encode().unwrap()).unwrap();
    let start = Instant::now();
    while !emu.is_finished() && start.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(emu.is_finished());
    // The master is closed: the host's reads fail or see the end instead of timing out.
    let mut buf = [0u8; 16];
    match host.read(&mut buf) {
        Ok(n) => assert_eq!(n, 0),
        Err(e) => assert_ne!(e.kind(), std::io::ErrorKind::TimedOut, "{e}"),
    }
    assert_eq!(emu.stop().unwrap(), ServeEnd::Unplugged);
}

#[test]
fn a_host_that_closes_its_end_ends_the_server() {
    let (master, host) = TTYPort::pair().unwrap();
    let emu = EmulatorThread::spawn(
        master,
        Emulator::new(EmulatorOptions::default()),
        ServeOptions::default(),
    )
    .unwrap();
    drop(host);
    let start = Instant::now();
    while !emu.is_finished() && start.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(2));
    }
    assert_eq!(emu.stop().unwrap(), ServeEnd::HostClosed);
}

#[test]
fn a_named_pty_serves_a_host_that_opens_its_path() {
    let pty = open_named_pty().unwrap();
    let path = pty.path().to_string();
    assert!(path.starts_with("/dev/"), "{path}");
    let emu = EmulatorThread::spawn_named(
        pty,
        Emulator::new(EmulatorOptions::default()),
        None,
        ServeOptions::default(),
    )
    .unwrap();
    assert_eq!(emu.path(), Some(path.as_str()));
    for _ in 0..2 {
        // Open, talk, close, and again: the server outlives a host.
        let mut host = serialport::new(&path, 1_000_000)
            .timeout(Duration::from_millis(20))
            .open_native()
            .unwrap();
        let (s, _) = exchange(&mut host, &Instruction::Ping { id: 200 }, 1, ANSWER_WAIT);
        assert_eq!(s.len(), 1);
        drop(host);
        std::thread::sleep(Duration::from_millis(20));
        assert!(!emu.is_finished());
    }
    assert_eq!(emu.stop().unwrap(), ServeEnd::Stopped);
}

#[test]
fn sync_write_entries_for_absent_ids_are_ignored() {
    let mut e = powered();
    let mut s = SyncWrite::new(mx28::GOAL_POSITION, 2);
    s.push(21, &[0, 1]).unwrap();
    s.push(3, &[0, 1]).unwrap();
    assert!(e.handle(&Instruction::SyncWrite(s)).is_empty());
    assert_eq!(e.servo(JointId::RShoulderRoll).goal_ticks, 256);
}

// ---- fidelity: the chain of a BULK_READ, angle limits, Realtime Tick, speed, load, MOVING ----

fn ids_of(replies: &[Reply]) -> Vec<u8> {
    replies.iter().map(|r| r.id).collect()
}

fn bulk(items: &[(u8, u8, u8)]) -> Instruction {
    Instruction::BulkRead(
        items
            .iter()
            .map(|&(id, address, length)| BulkReadItem {
                length,
                id,
                address,
            })
            .collect(),
    )
}

#[test]
fn bulk_read_stops_at_the_first_device_that_does_not_answer() {
    let mut e = powered();
    let all = [(1, 36, 2), (2, 36, 2), (3, 36, 2)];
    assert_eq!(ids_of(&e.handle(&bulk(&all))), [1, 2, 3]);
    // An ID nobody has: the devices listed after it wait for its status for ever.
    let absent = [(1, 36, 2), (50, 36, 2), (2, 36, 2)];
    assert_eq!(ids_of(&e.handle(&bulk(&absent))), [1]);
    let first_absent = [(50, 36, 2), (1, 36, 2)];
    assert!(e.handle(&bulk(&first_absent)).is_empty());
    // A device at status return level 0 answers no read: the same.
    write(&mut e, 2, mx28::STATUS_RETURN_LEVEL, &[0]);
    assert_eq!(ids_of(&e.handle(&bulk(&all))), [1]);
    // A READ past the table is answered (RANGE, no data): the chain goes on.
    write(&mut e, 2, mx28::STATUS_RETURN_LEVEL, &[2]);
    let range = [(1, 73, 2), (2, 36, 2)];
    let s = statuses(&e.handle(&bulk(&range)));
    assert_eq!(s.iter().map(|s| s.id).collect::<Vec<_>>(), [1, 2]);
    assert_eq!(s[0].error, ErrorBits::RANGE);
    // A dead device.
    let mut d = with_faults("dead@2:0");
    assert_eq!(ids_of(&d.handle(&bulk(&all))), [1]);
}

#[test]
fn a_goal_outside_the_angle_limits_answers_angle_limit_and_stops_at_the_limit() {
    let mut e = powered();
    write(&mut e, 1, mx28::TORQUE_ENABLE, &[1]);
    // CW 1000, CCW 3000.
    let r = write(&mut e, 1, mx28::CW_ANGLE_LIMIT, &[0xE8, 0x03, 0xB8, 0x0B]);
    assert_eq!(status(&r[0]).error, ErrorBits::empty());
    let goal = |e: &mut Emulator, ticks: u16| {
        let r = write(e, 1, mx28::GOAL_POSITION, &ticks.to_le_bytes());
        status(&r[0]).error
    };
    assert_eq!(goal(&mut e, 3500), ErrorBits::ANGLE_LIMIT);
    let s = e.servo(JointId::RShoulderPitch);
    assert_eq!((s.goal_ticks, s.present_ticks), (3000, 3000));
    assert_eq!(u16_of(&read(&mut e, 1, mx28::GOAL_POSITION, 2)), 3000);
    assert_eq!(goal(&mut e, 200), ErrorBits::ANGLE_LIMIT);
    assert_eq!(e.servo(JointId::RShoulderPitch).present_ticks, 1000);
    assert_eq!(goal(&mut e, 2500), ErrorBits::empty());
    assert_eq!(goal(&mut e, 1000), ErrorBits::empty());
    // The bit belongs to the answer of that write, not to later ones.
    assert_eq!(
        status(&e.handle(&Instruction::Ping { id: 1 })[0]).error,
        ErrorBits::empty()
    );
    // Above 4095 is still out of the register's range: refused whole.
    assert_eq!(goal(&mut e, 4096), ErrorBits::RANGE);
    assert_eq!(e.servo(JointId::RShoulderPitch).goal_ticks, 1000);
    // A SYNC_WRITE is clamped the same (and never answered); other servos keep 0..=4095.
    e.handle(&goal_sync_write(&commands(|_| 3900)));
    assert_eq!(e.servo(JointId::RShoulderPitch).goal_ticks, 3000);
    assert_eq!(e.servo(JointId::LShoulderPitch).goal_ticks, 3900);
    // So is an ACTION of a held REG_WRITE, which answers with the bit.
    e.handle(&Instruction::RegWrite {
        id: 1,
        address: mx28::GOAL_POSITION,
        data: 4000u16.to_le_bytes().to_vec(),
    });
    let r = e.handle(&Instruction::Action { id: 1 });
    assert_eq!(status(&r[0]).error, ErrorBits::ANGLE_LIMIT);
    // Wheel mode (both 0) and multi-turn (both 4095) have no angle limit.
    for limits in [[0, 0, 0, 0], [0xFF, 0x0F, 0xFF, 0x0F]] {
        write(&mut e, 1, mx28::CW_ANGLE_LIMIT, &limits);
        assert_eq!(goal(&mut e, 4000), ErrorBits::empty());
        assert_eq!(goal(&mut e, 10), ErrorBits::empty());
    }
    // With the bit in SHUTDOWN the motor's output goes to 0: torque off.
    write(&mut e, 1, mx28::CW_ANGLE_LIMIT, &[0xE8, 0x03, 0xB8, 0x0B]);
    write(&mut e, 1, mx28::SHUTDOWN, &[ErrorBits::ANGLE_LIMIT.bits()]);
    assert!(e.servo(JointId::RShoulderPitch).torque_enabled);
    assert_eq!(goal(&mut e, 3500), ErrorBits::ANGLE_LIMIT);
    assert!(!e.servo(JointId::RShoulderPitch).torque_enabled);
}

#[test]
fn realtime_tick_counts_milliseconds_since_power_on_and_wraps_after_32767() {
    let mut e = Emulator::new(EmulatorOptions::default());
    e.advance(2.0);
    e.handle(&dxl_power(true));
    let tick = |e: &mut Emulator| u16_of(&read(e, 9, mx28::REALTIME_TICK, 2));
    assert_eq!(tick(&mut e), 0);
    e.advance(0.1234);
    assert_eq!(tick(&mut e), 123);
    e.advance_to(2.0 + 32.767);
    assert_eq!(tick(&mut e), 32_767);
    e.advance(0.001);
    assert_eq!(tick(&mut e), 0);
    e.advance_to(2.0 + 40.0);
    assert_eq!(tick(&mut e), 40_000 - 32_768);
    // The clock never runs back; a power cycle restarts the count.
    e.advance_to(1.0);
    assert_eq!(tick(&mut e), 40_000 - 32_768);
    e.handle(&dxl_power(false));
    e.advance(0.5);
    e.handle(&dxl_power(true));
    assert_eq!(tick(&mut e), 0);
    // In lockstep, 5 ms per SYNC_WRITE.
    let mut l = with_faults("none");
    for _ in 0..7 {
        l.handle(&goal_sync_write(&commands(|_| 2048)));
    }
    assert_eq!(u16_of(&read(&mut l, 3, mx28::REALTIME_TICK, 2)), 70);
}

fn external() -> Emulator {
    let mut e = Emulator::new(EmulatorOptions {
        servo_model: ServoModel::External,
        ..EmulatorOptions::default()
    });
    e.handle(&dxl_power(true));
    e
}

/// A plant state with every joint at `ticks`, moving at `velocity` rad/s under `torque` N·m.
fn plant_state(ticks: u16, velocity: f64, torque: f64) -> PlantState {
    PlantState {
        sensors: SensorFrame {
            encoders: Joints::splat(ticks),
            fsr: [[0; 4]; 2],
            gyro: [512; 3],
            accel: [512, 512, 640],
        },
        joint_velocity: Joints::splat(velocity),
        servo_torque: Joints::splat(torque),
    }
}

#[test]
fn present_speed_and_load_come_from_the_plant_with_ccw_positive() {
    let mut e = external();
    let speed_load = |e: &mut Emulator, id: u8| {
        let s = read(e, id, mx28::PRESENT_SPEED, 4);
        (
            u16::from_le_bytes([s.params[0], s.params[1]]),
            u16::from_le_bytes([s.params[2], s.params[3]]),
        )
    };
    assert_eq!(speed_load(&mut e, 4), (0, 0));
    // +1 rad/s = 9.55 rpm = 84 units of 0.114 rpm, CCW; 1.25 N·m = 50 % of 2.5 N·m, CCW.
    e.set_plant_state(&plant_state(2048, 1.0, 1.25));
    assert_eq!(speed_load(&mut e, 4), (84, 500));
    // The other way: bit 10; beyond full scale: 1023.
    e.set_plant_state(&plant_state(2048, -1.0, -3.0));
    assert_eq!(speed_load(&mut e, 4), (1024 + 84, 1024 + 1023));
    // Decoded back, through the same table conversions a client uses.
    let (s, l) = speed_load(&mut e, 4);
    assert!((mx28::speed_from_register(s) + 1.0).abs() < 0.01);
    assert!((mx28::load_from_register(l) + 2.5575).abs() < 1e-9);
    // An instant-goal servo has no dynamics: speed and load stay 0 however it moves.
    let mut i = powered();
    write(&mut i, 0xFE, mx28::TORQUE_ENABLE, &[1]);
    write(&mut i, 4, mx28::GOAL_POSITION, &1000u16.to_le_bytes());
    assert_eq!(
        i.servo(JointId::from_dynamixel_id(4).unwrap())
            .present_ticks,
        1000
    );
    assert_eq!(speed_load(&mut i, 4), (0, 0));
    assert_eq!(read(&mut i, 4, mx28::MOVING, 1).params, [0]);
}

#[test]
fn moving_is_set_by_a_new_goal_and_cleared_on_arrival_or_once_stalled() {
    let mut e = external();
    let moving = |e: &mut Emulator| read(e, 7, mx28::MOVING, 1).params[0];
    e.set_plant_state(&plant_state(2048, 0.0, 0.0));
    // Torque off: never moving.
    write(&mut e, 7, mx28::GOAL_POSITION, &3000u16.to_le_bytes());
    assert_eq!(moving(&mut e), 0);
    // Torque on with the goal away: moving at once, before the servo has started.
    write(&mut e, 7, mx28::TORQUE_ENABLE, &[1]);
    assert_eq!(moving(&mut e), 1);
    for k in 1..=10u16 {
        e.advance(0.005);
        e.set_plant_state(&plant_state(2048 + 90 * k, 2.0, 0.5));
        assert_eq!(moving(&mut e), 1, "period {k}");
    }
    // Within ARRIVED_TICKS of the goal: done.
    e.set_plant_state(&plant_state(3000 - ARRIVED_TICKS, 0.5, 0.1));
    assert_eq!(moving(&mut e), 0);
    // A new goal it cannot reach (blocked at 3500): moving until it has stood still SETTLE_S.
    write(&mut e, 7, mx28::GOAL_POSITION, &4000u16.to_le_bytes());
    assert_eq!(moving(&mut e), 1);
    e.advance(0.01);
    e.set_plant_state(&plant_state(3500, 0.0, 2.5));
    let stalled_at = e.time_s();
    while e.time_s() - stalled_at < SETTLE_S - 0.006 {
        e.advance(0.005);
        e.set_plant_state(&plant_state(3500, 0.0, 2.5));
        assert_eq!(moving(&mut e), 1);
    }
    e.advance(0.01);
    e.set_plant_state(&plant_state(3500, 0.0, 2.5));
    assert_eq!(moving(&mut e), 0);
    // The same goal written again is no new command.
    write(&mut e, 7, mx28::GOAL_POSITION, &4000u16.to_le_bytes());
    assert_eq!(moving(&mut e), 0);
    assert!(!e.moving()[JointId::from_dynamixel_id(7).unwrap()]);
}

#[test]
fn a_simulated_robot_is_driven_to_the_goals_with_torque_on_and_holds_where_torque_went_off() {
    let mut e = Emulator::new(EmulatorOptions {
        servo_model: ServoModel::External,
        ..EmulatorOptions::default()
    });
    // Unpowered: every servo holds where it was placed (2048).
    e.set_plant_state(&plant_state(2100, 0.0, 0.0));
    assert_eq!(e.drive_ticks(), Joints::splat(2048));
    // Booted: torque off, holding the present position; the goal register is not a drive.
    e.handle(&dxl_power(true));
    assert_eq!(e.drive_ticks(), Joints::splat(2100));
    e.handle(&goal_sync_write(&commands(|_| 1500)));
    assert_eq!(e.drive_ticks(), Joints::splat(2100));
    write(&mut e, 0xFE, mx28::TORQUE_ENABLE, &[1]);
    assert_eq!(e.drive_ticks(), Joints::splat(1500));
    e.set_plant_state(&plant_state(1600, 0.0, 0.0));
    let knee = JointId::RKnee;
    write(&mut e, knee.dynamixel_id(), mx28::TORQUE_ENABLE, &[0]);
    let drive = e.drive_ticks();
    assert_eq!((drive[knee], drive[JointId::LKnee]), (1600, 1500));
    // An overload that shuts the torque down holds it too.
    let mut f = Emulator::new(EmulatorOptions {
        servo_model: ServoModel::External,
        faults: "overload@5:1".parse().unwrap(),
        ..EmulatorOptions::default()
    });
    f.handle(&dxl_power(true));
    write(&mut f, 0xFE, mx28::TORQUE_ENABLE, &[1]);
    f.handle(&goal_sync_write(&commands(|_| 1000)));
    f.set_plant_state(&plant_state(1200, 0.0, 0.0));
    f.advance(1.0);
    let elbow = JointId::from_dynamixel_id(5).unwrap();
    assert_eq!(f.drive_ticks()[elbow], 1200);
    assert_eq!(f.drive_ticks()[JointId::LKnee], 1000);
}

// ---- fidelity over a pseudo-terminal: the wire clock, real time, the host's resumed chain ----

#[test]
fn separate_writes_queue_on_the_wire_and_are_answered_no_faster_than_1_mbps() {
    let (master, mut host) = TTYPort::pair().unwrap();
    host.set_timeout(Duration::from_millis(20)).unwrap();
    let emu = EmulatorThread::spawn(
        master,
        Emulator::new(EmulatorOptions::default()),
        ServeOptions::default(),
    )
    .unwrap();
    // Warm up (the first exchange starts the thread's read loop).
    let (s, _) = exchange(&mut host, &Instruction::Ping { id: 200 }, 1, ANSWER_WAIT);
    assert_eq!(s.len(), 1);
    let sync = goal_sync_write(&commands(|_| 2048)).encode().unwrap();
    assert_eq!(sync.len(), 148);
    let start = Instant::now();
    // Five SYNC_WRITEs, each its own write (the emulator reads each by itself), then a PING: the
    // PING cannot be answered before all of them and itself have crossed the wire.
    for _ in 0..5 {
        host.write_all(&sync).unwrap();
        std::thread::sleep(Duration::from_micros(200));
    }
    let (s, _) = exchange(&mut host, &Instruction::Ping { id: 200 }, 1, ANSWER_WAIT);
    let waited = start.elapsed();
    assert_eq!(s.len(), 1);
    let wire = Duration::from_micros(10 * (5 * 148 + 6 + 6));
    assert!(waited >= wire, "{waited:?} < {wire:?}");
    assert_eq!(emu.stop().unwrap(), ServeEnd::Stopped);
}

#[test]
fn in_real_time_the_clock_is_the_wall_clock_without_any_sync_write() {
    let (master, mut host) = TTYPort::pair().unwrap();
    host.set_timeout(Duration::from_millis(20)).unwrap();
    let emu = EmulatorThread::spawn(
        master,
        Emulator::new(EmulatorOptions::default()),
        ServeOptions {
            real_time: true,
            ..ServeOptions::default()
        },
    )
    .unwrap();
    let (s, _) = exchange(&mut host, &dxl_power(true), 1, ANSWER_WAIT);
    assert_eq!(s.len(), 1);
    let tick = |host: &mut TTYPort| {
        let read = Instruction::Read {
            id: 20,
            address: mx28::REALTIME_TICK,
            length: 2,
        };
        let (s, _) = exchange(host, &read, 1, ANSWER_WAIT);
        u16_of(&s[0])
    };
    let first = tick(&mut host);
    std::thread::sleep(Duration::from_millis(60));
    let second = tick(&mut host);
    let elapsed_ms = (second + 32_768 - first) % 32_768;
    assert!(elapsed_ms >= 59, "{first} → {second}");
    assert!(emu.with_emulator(|e| e.time_s()) >= 0.06);
    assert_eq!(emu.stop().unwrap(), ServeEnd::Stopped);
}

/// A toy robot behind the bus: each servo moves towards its drive at most `rate` ticks a
/// period, and reports that speed and a load proportional to what is left; each step costs
/// `cost` of wall time.
struct ToyPlant {
    at: Joints<f64>,
    velocity: Joints<f64>,
    rate: f64,
    cost: Duration,
    steps: Arc<std::sync::atomic::AtomicU64>,
}

impl ToyPlant {
    const PERIOD_S: f64 = 0.005;

    fn new(rate: f64, cost: Duration) -> ToyPlant {
        ToyPlant {
            at: Joints::splat(2048.0),
            velocity: Joints::splat(0.0),
            rate,
            cost,
            steps: Arc::default(),
        }
    }
}

impl Plant for ToyPlant {
    fn state(&self) -> PlantState {
        PlantState {
            sensors: SensorFrame {
                encoders: self.at.map(|t| t.round() as u16),
                fsr: [[0; 4]; 2],
                gyro: [512; 3],
                accel: [512, 512, 640],
            },
            joint_velocity: self.velocity,
            servo_torque: self.velocity.map(|v| 0.1 * v),
        }
    }

    fn period_s(&self) -> f64 {
        Self::PERIOD_S
    }

    fn step(&mut self, drive: &Joints<u16>) -> Result<PlantState, String> {
        std::thread::sleep(self.cost);
        for j in JointId::ALL {
            let step = (f64::from(drive[j]) - self.at[j]).clamp(-self.rate, self.rate);
            self.at[j] += step;
            self.velocity[j] = step / crate::sensors::TICKS_PER_RAD / Self::PERIOD_S;
        }
        self.steps.fetch_add(1, Ordering::Relaxed);
        Ok(self.state())
    }
}

fn toy_emulator(plant: ToyPlant, real_time: bool) -> (EmulatorThread, String) {
    let pty = open_named_pty().unwrap();
    let path = pty.path().to_string();
    let emu = EmulatorThread::spawn_named(
        pty,
        Emulator::new(EmulatorOptions {
            servo_model: ServoModel::External,
            tick_period_s: (!real_time).then_some(ToyPlant::PERIOD_S),
            ..EmulatorOptions::default()
        }),
        Some(Box::new(plant)),
        ServeOptions {
            real_time,
            ..ServeOptions::default()
        },
    )
    .unwrap();
    (emu, path)
}

fn client(path: &str) -> crate::bus::host::Host<TTYPort> {
    let port = serialport::new(path, 1_000_000)
        .timeout(Duration::from_millis(20))
        .open_native()
        .unwrap();
    crate::bus::host::Host::new(port, Duration::from_millis(50))
}

fn ask(host: &mut crate::bus::host::Host<TTYPort>, i: &Instruction, params: usize) -> StatusPacket {
    host.request(i, params).unwrap().unwrap()
}

fn read_u16(host: &mut crate::bus::host::Host<TTYPort>, id: u8, address: u8) -> u16 {
    let s = ask(
        host,
        &Instruction::Read {
            id,
            address,
            length: 2,
        },
        2,
    );
    u16_of(&s)
}

#[test]
fn in_real_time_the_plant_runs_without_writes_so_a_goal_polled_for_is_reached() {
    let (emu, path) = toy_emulator(ToyPlant::new(20.0, Duration::ZERO), true);
    let mut host = client(&path);
    ask(&mut host, &dxl_power(true), 0);
    let steps = emu.with_emulator(|e| e.plant_stats().periods);
    // Nobody writes: the world goes on all the same.
    std::thread::sleep(Duration::from_millis(200));
    let later = emu.with_emulator(|e| e.plant_stats().periods);
    assert!(later >= steps + 5, "{steps} → {later} periods");
    // What a Dynamixel SDK example does: torque on, a goal, then poll the present position.
    let w = |address: u8, data: &[u8]| Instruction::Write {
        id: 1,
        address,
        data: data.to_vec(),
    };
    ask(&mut host, &w(mx28::TORQUE_ENABLE, &[1]), 0);
    // 1500 ticks at 20 a period: 75 periods, 0.375 s.
    ask(
        &mut host,
        &w(mx28::GOAL_POSITION, &3548u16.to_le_bytes()),
        0,
    );
    let start = Instant::now();
    let (mut saw_moving, mut saw_speed) = (false, false);
    loop {
        let present = read_u16(&mut host, 1, mx28::PRESENT_POSITION);
        let s = ask(
            &mut host,
            &Instruction::Read {
                id: 1,
                address: mx28::PRESENT_SPEED,
                length: 2,
            },
            2,
        );
        saw_speed |= mx28::directional_value(u16_of(&s)) > 0;
        saw_moving |= ask(
            &mut host,
            &Instruction::Read {
                id: 1,
                address: mx28::MOVING,
                length: 1,
            },
            1,
        )
        .params[0]
            == 1;
        if present.abs_diff(3548) <= 2 {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "stuck at {present}"
        );
    }
    assert!(saw_moving && saw_speed);
    // Arrived: MOVING clears (within a few periods of the last one published).
    let start = Instant::now();
    while ask(
        &mut host,
        &Instruction::Read {
            id: 1,
            address: mx28::MOVING,
            length: 1,
        },
        1,
    )
    .params[0]
        != 0
    {
        assert!(start.elapsed() < Duration::from_secs(2));
    }
    // The other servos held where they were; nothing went late on an idle toy.
    assert_eq!(read_u16(&mut host, 2, mx28::PRESENT_POSITION), 2048);
    assert_eq!(emu.stop().unwrap(), ServeEnd::Stopped);
}

#[test]
fn in_lockstep_the_world_stands_still_without_sync_writes() {
    let plant = ToyPlant::new(20.0, Duration::ZERO);
    let steps = Arc::clone(&plant.steps);
    let (emu, path) = toy_emulator(plant, false);
    let mut host = client(&path);
    ask(&mut host, &dxl_power(true), 0);
    write_all_torque(&mut host);
    let w = Instruction::Write {
        id: 1,
        address: mx28::GOAL_POSITION,
        data: 2648u16.to_le_bytes().to_vec(),
    };
    ask(&mut host, &w, 0);
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(read_u16(&mut host, 1, mx28::PRESENT_POSITION), 2048);
    assert_eq!(steps.load(Ordering::Relaxed), 0);
    // Each SYNC_WRITE + BULK_READ is one period.
    for _ in 0..3 {
        host.send(&[&goal_sync_write(&commands(|_| 2648))]).unwrap();
        let items = crate::bus::cycle::robot_bulk_items(Some(1));
        let expect: Vec<_> = items
            .iter()
            .map(|i| crate::bus::host::Expect {
                id: i.id,
                params: usize::from(i.length),
            })
            .collect();
        let x = host
            .exchange(&[&Instruction::BulkRead(items)], &expect, None)
            .unwrap();
        assert!(x.replies.iter().all(Result::is_ok));
    }
    // (The READ is answered once the period after the last BULK_READ has been computed.)
    assert_eq!(read_u16(&mut host, 1, mx28::PRESENT_POSITION), 2048 + 40);
    assert_eq!(steps.load(Ordering::Relaxed), 3);
    assert_eq!(emu.stop().unwrap(), ServeEnd::Stopped);
}

fn write_all_torque(host: &mut crate::bus::host::Host<TTYPort>) {
    host.send(&[&Instruction::Write {
        id: BROADCAST_ID,
        address: mx28::TORQUE_ENABLE,
        data: vec![1],
    }])
    .unwrap();
}

#[test]
fn a_plant_slower_than_real_time_is_counted_late_and_drops_its_backlog() {
    // Each 5 ms period costs 15 ms.
    let started = Instant::now();
    let (emu, path) = toy_emulator(ToyPlant::new(20.0, Duration::from_millis(15)), true);
    let mut host = client(&path);
    ask(&mut host, &Instruction::Ping { id: 200 }, 0);
    std::thread::sleep(Duration::from_millis(400));
    let stats = emu.with_emulator(|e| e.plant_stats());
    let elapsed_s = started.elapsed().as_secs_f64();
    assert!(stats.late > 0 && stats.dropped > 0, "{stats:?}");
    // At most one period per 15 ms has run, a third of real time.
    assert!(stats.periods as f64 <= elapsed_s / 0.015 + 1.0, "{stats:?}");
    assert!(stats.max_lag_s > ToyPlant::PERIOD_S, "{stats:?}");
    // The bus still answers meanwhile.
    ask(&mut host, &Instruction::Ping { id: 200 }, 0);
    assert_eq!(emu.stop().unwrap(), ServeEnd::Stopped);
}

#[test]
fn the_host_asks_again_for_the_devices_after_a_silent_one_in_a_bulk_read() {
    let (master, host_port) = TTYPort::pair().unwrap();
    let emu = EmulatorThread::spawn(
        master,
        Emulator::new(EmulatorOptions {
            faults: "dead@112:0".parse().unwrap(),
            ..EmulatorOptions::default()
        }),
        ServeOptions::default(),
    )
    .unwrap();
    let mut host = crate::bus::host::Host::new(host_port, Duration::from_millis(20));
    host.request(&dxl_power(true), 0).unwrap().unwrap();
    let items = crate::bus::cycle::robot_bulk_items(Some(13));
    let bulk = Instruction::BulkRead(items.clone());
    let expect: Vec<_> = items
        .iter()
        .map(|i| crate::bus::host::Expect {
            id: i.id,
            params: usize::from(i.length),
        })
        .collect();
    let x = host.exchange(&[&bulk], &expect, None).unwrap();
    assert!(x.replies[0].is_ok(), "{:?}", x.replies);
    assert_eq!(x.replies[1], Err(crate::bus::host::ReplyFault::Timeout));
    assert!(
        x.replies[2].is_ok() && x.replies[3].is_ok(),
        "{:?}",
        x.replies
    );
    // The request, then a BULK_READ of the two blocks after the silent board.
    let rest = Instruction::BulkRead(items[2..].to_vec());
    assert_eq!(x.bytes_written, bulk.wire_len() + rest.wire_len());
    assert_eq!(emu.with_emulator(|e| e.stats().bulk_reads), 2);
    // Without a silent device there is no second request.
    let ok = crate::bus::cycle::robot_bulk_items(Some(13))
        .into_iter()
        .filter(|i| i.id != 112)
        .collect::<Vec<_>>();
    let expect_ok: Vec<_> = ok
        .iter()
        .map(|i| crate::bus::host::Expect {
            id: i.id,
            params: usize::from(i.length),
        })
        .collect();
    let bulk_ok = Instruction::BulkRead(ok);
    let x = host.exchange(&[&bulk_ok], &expect_ok, None).unwrap();
    assert!(x.replies.iter().all(Result::is_ok));
    assert_eq!(x.bytes_written, bulk_ok.wire_len());
    drop(host);
    let _ = emu.stop();
}
