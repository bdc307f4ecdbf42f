//! Emulator tests: the device semantics through the pure state machine, the faults and their
//! text form, and a host session over a real pseudo-terminal.

use std::io::{Read, Write};
use std::time::{Duration, Instant};

use proptest::prelude::*;
use serialport::{SerialPort, TTYPort};

use super::*;
use crate::bus::cycle::{ServoCommand, dxl_power, goal_sync_write, sensor_bulk_read};
use crate::bus::decoder::Decoder;
use crate::bus::protocol::{SyncWrite, instruction};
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
    assert_eq!(ids(&mut e), [200, 111]);
    assert!(e.handle(&Instruction::Ping { id: 112 }).is_empty());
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
    assert_eq!(all_lost.stats().dropped - before, 3);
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
