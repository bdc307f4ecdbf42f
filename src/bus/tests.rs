//! Tests of the packets, the decoder, the tables and the cycle: snapshot tests against the
//! manual's and the framework's packets (darwin-op.md §2.5–2.7), round trips, and properties of
//! the decoder on hostile byte streams.

use proptest::prelude::*;

use super::cycle::{
    ServoCommand, cycle_budget, darwin_cycle_budget, dxl_power, goal_sync_write, head_led,
    sensor_bulk_items, sensor_bulk_read,
};
use super::decoder::{CAPACITY, DecodeError, Decoder};
use super::protocol::{
    BROADCAST_ID, BulkReadItem, EncodeError, ErrorBits, Frame, Instruction, InstructionError,
    MAX_PARAMS, StatusPacket, SyncWrite, checksum, instruction,
};
use super::table::{Cm730Block, FsrBlock, cm730, fsr, fsr_register_corners, id, mx28};
use crate::Side;
use crate::model::{JointId, Joints};

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

/// Every frame in `bytes`, errors dropped.
fn frames(bytes: &[u8]) -> Vec<Frame> {
    let mut d = Decoder::new();
    d.push(bytes);
    std::iter::from_fn(|| d.pull())
        .filter_map(Result::ok)
        .collect()
}

fn decode_instruction(bytes: &[u8]) -> Instruction {
    let f = frames(bytes);
    assert_eq!(f.len(), 1, "{bytes:02X?}");
    Instruction::try_from(&f[0]).unwrap()
}

// ---- protocol: the manual's and the framework's packets, byte for byte ----

#[test]
fn manual_sync_write_example_byte_for_byte() {
    let mut s = SyncWrite::new(0x1E, 4);
    s.push(0, &[0x10, 0x00, 0x50, 0x01]).unwrap();
    s.push(1, &[0x20, 0x02, 0x60, 0x03]).unwrap();
    let bytes = hex("FF FF FE 0E 83 1E 04 00 10 00 50 01 01 20 02 60 03 67");
    let i = Instruction::SyncWrite(s);
    assert_eq!(i.encode().unwrap(), bytes);
    assert_eq!(i.wire_len(), bytes.len());
    assert_eq!(decode_instruction(&bytes), i);
}

#[test]
fn manual_bulk_read_example_byte_for_byte() {
    let i = Instruction::BulkRead(vec![
        BulkReadItem {
            length: 2,
            id: 1,
            address: 0x1E,
        },
        BulkReadItem {
            length: 2,
            id: 2,
            address: 0x24,
        },
    ]);
    let bytes = hex("FF FF FE 09 92 00 02 01 1E 02 02 24 1D");
    assert_eq!(i.encode().unwrap(), bytes);
    assert_eq!(decode_instruction(&bytes), i);
}

#[test]
fn power_on_and_head_led_packets_byte_for_byte() {
    assert_eq!(
        dxl_power(true).encode().unwrap(),
        hex("FF FF C8 04 03 18 01 17")
    );
    assert_eq!(
        head_led(0x03E0).encode().unwrap(),
        hex("FF FF C8 05 03 1A E0 03 32")
    );
}

#[test]
fn framework_bulk_read_byte_for_byte() {
    // The reference marks these bytes an inference; the checksum was recomputed by hand:
    // ~(FE+0C+92+00+1E+C8+18+0A+70+1A+0A+6F+1A) & FF = 3E.
    let bytes = hex("FF FF FE 0C 92 00 1E C8 18 0A 70 1A 0A 6F 1A 3E");
    assert_eq!(sensor_bulk_read().encode().unwrap(), bytes);
    assert_eq!(checksum(0xFE, 0x0C, 0x92, &bytes[5..15]), 0x3E);
    assert_eq!(decode_instruction(&bytes), sensor_bulk_read());
}

#[test]
fn ping_status_from_the_manual() {
    // Status of ID 1 with no error: FF FF 01 02 00 FC.
    let s = StatusPacket {
        id: 1,
        error: ErrorBits::empty(),
        params: vec![],
    };
    assert_eq!(s.encode().unwrap(), hex("FF FF 01 02 00 FC"));
    assert_eq!(
        Instruction::Ping { id: 1 }.encode().unwrap(),
        hex("FF FF 01 02 01 FB")
    );
}

#[test]
fn every_instruction_round_trips() {
    let mut sync = SyncWrite::new(mx28::GOAL_POSITION, 2);
    for id in 1..=20 {
        sync.push(id, &[id, 0x08]).unwrap();
    }
    let all = [
        Instruction::Ping { id: 7 },
        Instruction::Read {
            id: 3,
            address: 36,
            length: 2,
        },
        Instruction::Write {
            id: 200,
            address: 24,
            data: vec![1],
        },
        Instruction::RegWrite {
            id: 4,
            address: 30,
            data: vec![0, 8],
        },
        Instruction::Action { id: BROADCAST_ID },
        Instruction::Reset { id: 9 },
        Instruction::SyncWrite(sync),
        sensor_bulk_read(),
    ];
    for i in all {
        let bytes = i.encode().unwrap();
        assert_eq!(bytes.len(), i.wire_len());
        assert_eq!(decode_instruction(&bytes), i);
    }
}

#[test]
fn status_round_trips_with_its_error_bits() {
    let s = StatusPacket {
        id: 112,
        error: ErrorBits::OVERLOAD | ErrorBits::RANGE,
        params: (0..10).collect(),
    };
    let f = frames(&s.encode().unwrap());
    assert_eq!(f.len(), 1);
    assert_eq!(StatusPacket::from(f[0].clone()), s);
    assert_eq!(s.wire_len(), 16);
}

#[test]
fn error_bits_have_names() {
    assert_eq!(ErrorBits::empty().to_string(), "none");
    let all: Vec<_> = ErrorBits::from_bits(0xFF).names().collect();
    assert_eq!(
        all,
        [
            "input voltage",
            "angle limit",
            "overheating",
            "range",
            "checksum",
            "overload",
            "instruction",
            "bit 7"
        ]
    );
    let e = ErrorBits::OVERHEATING | ErrorBits::OVERLOAD;
    assert_eq!(e.bits(), 0x24);
    assert_eq!(e.to_string(), "overheating, overload");
    assert!(e.contains(ErrorBits::OVERLOAD) && !e.contains(ErrorBits::RANGE));
    let mut m = e;
    m.remove(ErrorBits::OVERLOAD);
    m.insert(ErrorBits::CHECKSUM);
    assert_eq!(m, ErrorBits::OVERHEATING | ErrorBits::CHECKSUM);
    assert_eq!(format!("{m:?}"), "ErrorBits(overheating, checksum)");
}

#[test]
fn malformed_instructions_are_refused_with_a_reason() {
    let frame = |code, params: &[u8]| Frame {
        id: 1,
        code,
        params: params.to_vec(),
    };
    let err = |f: Frame| Instruction::try_from(&f).unwrap_err();
    assert_eq!(
        err(frame(0x07, &[])),
        InstructionError::Unknown { code: 0x07 }
    );
    for (code, params) in [
        (instruction::PING, &[1u8][..]),
        (instruction::READ, &[36]),
        (instruction::WRITE, &[30]),
        (instruction::SYNC_WRITE, &[30, 2, 1, 0]),
        (instruction::SYNC_WRITE, &[30, 0, 1]),
        (instruction::BULK_READ, &[0, 2, 1]),
        (instruction::BULK_READ, &[1, 2, 1, 30]),
    ] {
        let e = err(frame(code, params));
        assert!(
            matches!(e, InstructionError::Parameters { count, .. } if count == params.len()),
            "{e}"
        );
    }
    let e = err(frame(instruction::READ, &[36]));
    assert_eq!(
        e.to_string(),
        "READ with 1 parameter bytes: takes an address and a length"
    );
}

#[test]
fn oversized_packets_are_refused() {
    let w = Instruction::Write {
        id: 1,
        address: 0,
        data: vec![0; MAX_PARAMS],
    };
    assert_eq!(
        w.encode(),
        Err(EncodeError::TooLong {
            params: MAX_PARAMS + 1
        })
    );
    let ok = Instruction::Write {
        id: 1,
        address: 0,
        data: vec![0; MAX_PARAMS - 1],
    };
    assert_eq!(ok.encode().unwrap().len(), 259);
    let mut s = SyncWrite::new(30, 2);
    assert_eq!(
        s.push(1, &[1, 2, 3]),
        Err(EncodeError::SyncWriteLength {
            id: 1,
            expected: 2,
            got: 3
        })
    );
    for id in 0..83 {
        s.push(id, &[0, 0]).unwrap();
    }
    assert!(matches!(
        s.push(83, &[0, 0]),
        Err(EncodeError::TooLong { .. })
    ));
    assert_eq!(s.len(), 83);
}

// ---- decoder ----

#[test]
fn decoder_skips_garbage_and_reassembles_split_packets() {
    let ping = Instruction::Ping { id: 1 }.encode().unwrap();
    let read = sensor_bulk_read().encode().unwrap();
    let mut stream = vec![0x00, 0x13, 0xFF, 0x42];
    stream.extend(&ping);
    stream.extend([0xFF]);
    stream.extend(&read);
    let mut d = Decoder::new();
    let mut got = Vec::new();
    for b in &stream {
        d.push(std::slice::from_ref(b));
        while let Some(r) = d.pull() {
            got.push(r.unwrap());
        }
    }
    assert_eq!(got.len(), 2);
    assert_eq!(
        Instruction::try_from(&got[0]).unwrap(),
        Instruction::Ping { id: 1 }
    );
    assert_eq!(Instruction::try_from(&got[1]).unwrap(), sensor_bulk_read());
    assert_eq!(d.buffered(), 0);
    let st = d.stats();
    assert_eq!((st.frames, st.skipped_bytes), (2, 5));
    assert_eq!((st.checksum_errors, st.length_errors), (0, 0));
}

#[test]
fn decoder_finds_a_packet_that_started_inside_a_bad_one() {
    // A bad header claims 6 more bytes (LEN 5 + …); a real PING starts inside them.
    let ping = Instruction::Ping { id: 3 }.encode().unwrap();
    let mut stream = vec![0xFF, 0xFF, 0x09, 0x05, 0x03];
    stream.extend(&ping);
    let mut d = Decoder::new();
    d.push(&stream);
    assert!(matches!(
        d.pull(),
        Some(Err(DecodeError::Checksum {
            id: 0x09,
            len: 0x05,
            ..
        }))
    ));
    let f = d.pull().unwrap().unwrap();
    assert_eq!(
        Instruction::try_from(&f).unwrap(),
        Instruction::Ping { id: 3 }
    );
    assert!(d.pull().is_none());
    assert_eq!(d.stats().checksum_errors, 1);
}

#[test]
fn decoder_reports_bad_lengths_and_bad_checksums() {
    let mut bad = Instruction::Ping { id: 1 }.encode().unwrap();
    *bad.last_mut().unwrap() ^= 0x01;
    let mut stream = vec![0xFF, 0xFF, 0x05, 0x01];
    stream.extend(&bad);
    stream.extend(Instruction::Ping { id: 2 }.encode().unwrap());
    let mut d = Decoder::new();
    d.push(&stream);
    assert_eq!(d.pull(), Some(Err(DecodeError::Length { id: 5, len: 1 })));
    let e = d.pull().unwrap().unwrap_err();
    assert_eq!(e.id(), 1);
    assert_eq!(e.wire_len(), 6);
    assert_eq!(
        e.to_string(),
        "packet for ID 1: checksum 0xFA, expected 0xFB"
    );
    assert_eq!(d.pull().unwrap().unwrap().id, 2);
    assert!(d.pull().is_none());
    let st = d.stats();
    assert_eq!((st.length_errors, st.checksum_errors, st.frames), (1, 1, 1));
}

#[test]
fn decoder_waits_for_the_rest_of_a_packet_and_stays_bounded() {
    let mut d = Decoder::new();
    d.push(&[0xFF, 0xFF, 0x01]);
    assert!(d.pull().is_none());
    assert_eq!(d.buffered(), 3);
    d.push(&[0x02, 0x01]);
    assert!(d.pull().is_none());
    d.push(&[0xFB]);
    assert_eq!(d.pull().unwrap().unwrap().id, 1);
    // Without pulling, the buffer keeps only the newest CAPACITY bytes.
    d.push(&vec![0x00; 3 * CAPACITY]);
    d.push(&[0x00; 10]);
    assert_eq!(d.buffered(), CAPACITY);
    assert_eq!(d.stats().overflowed_bytes, 2 * CAPACITY as u64 + 10);
    assert!(d.pull().is_none());
    assert_eq!(d.buffered(), 0);
    d.clear();
    assert_eq!(d.buffered(), 0);
}

/// One piece of a hostile stream.
#[derive(Debug, Clone)]
enum Piece {
    /// A valid packet (the property: all of them are found, in order).
    Packet(Frame),
    /// Bytes with no `FF`: they cannot form a header.
    Noise(Vec<u8>),
    /// A fake header `FF FF id len` whose claimed packet is made to fail its checksum, and which
    /// may claim bytes of the valid packets after it.
    FakeHeader { id: u8, len: u8 },
}

fn frame_strategy() -> impl Strategy<Value = Frame> {
    (
        0u8..=0xFE,
        any::<u8>(),
        prop::collection::vec(any::<u8>(), 0..40),
    )
        .prop_map(|(id, code, params)| Frame { id, code, params })
}

fn piece_strategy() -> impl Strategy<Value = Piece> {
    prop_oneof![
        frame_strategy().prop_map(Piece::Packet),
        prop::collection::vec(0u8..=0xFE, 0..30).prop_map(Piece::Noise),
        (0u8..=0xFE, any::<u8>()).prop_map(|(id, len)| Piece::FakeHeader { id, len }),
    ]
}

/// Builds the stream; returns it with the valid frames in order and the number of fake headers.
/// Each fake header whose claimed packet would by chance have a valid checksum gets its ID
/// bumped, last header first (a header's ID byte only lies inside the claims of earlier ones),
/// so no fake packet is ever valid and the property cannot be flaky.
fn build_stream(pieces: &[Piece]) -> (Vec<u8>, Vec<Frame>, usize) {
    let mut bytes = Vec::new();
    let mut valid = Vec::new();
    let mut fakes = Vec::new();
    for p in pieces {
        match p {
            Piece::Packet(f) => {
                bytes.extend(f.encode().unwrap());
                valid.push(f.clone());
            }
            Piece::Noise(n) => bytes.extend(n),
            Piece::FakeHeader { id, len } => {
                fakes.push(bytes.len());
                bytes.extend([0xFF, 0xFF, *id, *len]);
            }
        }
    }
    // Padding without FF so that every claimed packet completes.
    bytes.extend(std::iter::repeat_n(0x00, 260));
    for &at in fakes.iter().rev() {
        let len = bytes[at + 3];
        if len < 2 {
            continue;
        }
        let end = at + 4 + usize::from(len);
        let valid_by_chance =
            |b: &[u8]| checksum(b[at + 2], len, b[at + 4], &b[at + 5..end - 1]) == b[end - 1];
        if valid_by_chance(&bytes) {
            bytes[at + 2] = if bytes[at + 2] == 0xFE {
                0x00
            } else {
                bytes[at + 2] + 1
            };
        }
        assert!(!valid_by_chance(&bytes));
    }
    (bytes, valid, fakes.len())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn decoder_never_panics_and_stays_bounded(
        bytes in prop::collection::vec(any::<u8>(), 0..3000),
        chunk in 1usize..700,
    ) {
        let mut d = Decoder::new();
        for c in bytes.chunks(chunk) {
            d.push(c);
            prop_assert!(d.buffered() <= CAPACITY);
            while let Some(r) = d.pull() {
                if let Ok(f) = r {
                    // Whatever it returns is a packet with a valid checksum.
                    let again = f.encode().unwrap();
                    prop_assert_eq!(frames(&again), vec![f]);
                }
            }
            prop_assert!(d.buffered() < 4 + 256);
        }
    }

    #[test]
    fn decoder_finds_every_packet_hidden_in_garbage(
        pieces in prop::collection::vec(piece_strategy(), 0..30),
        chunk in 1usize..100,
    ) {
        let (bytes, valid, fakes) = build_stream(&pieces);
        let mut d = Decoder::new();
        let mut found = Vec::new();
        let mut errors = 0;
        for c in bytes.chunks(chunk) {
            d.push(c);
            while let Some(r) = d.pull() {
                match r {
                    Ok(f) => found.push(f),
                    Err(_) => errors += 1,
                }
            }
        }
        prop_assert_eq!(found, valid);
        prop_assert_eq!(errors, fakes);
        prop_assert_eq!(d.stats().overflowed_bytes, 0);
    }
}

// ---- tables ----

#[test]
fn cm730_block_reads_the_registers_in_table_order() {
    let mut b = [0u8; 30];
    let put = |b: &mut [u8; 30], address: u8, v: u16| {
        let o = usize::from(address - 24);
        b[o..o + 2].copy_from_slice(&v.to_le_bytes());
    };
    put(&mut b, 38, 0x0101); // GYRO_Z
    put(&mut b, 40, 0x0202); // GYRO_Y
    put(&mut b, 42, 0x0303); // GYRO_X
    put(&mut b, 44, 0x0111); // ACC_X
    put(&mut b, 46, 0x0222); // ACC_Y
    put(&mut b, 48, 0x0333); // ACC_Z
    b[0] = 1;
    b[6] = 0b10;
    b[26] = 121;
    let block = Cm730Block::from_bytes(&b).unwrap();
    assert_eq!(block.gyro, [0x0303, 0x0202, 0x0101]);
    assert_eq!(block.accel, [0x0111, 0x0222, 0x0333]);
    assert!(block.dxl_power);
    assert_eq!((block.buttons, block.voltage_decivolts), (0b10, 121));
    assert_eq!(block.to_bytes(), b);
    let e = Cm730Block::from_bytes(&b[..29]).unwrap_err();
    assert_eq!(e.to_string(), "CM-730 block: 29 bytes, expected 30");
    assert_eq!(usize::from(cm730::BULK_LENGTH), 54 - 24);
}

#[test]
fn fsr_block_round_trips_and_maps_every_corner_once() {
    for side in Side::BOTH {
        let mut corners = fsr_register_corners(side);
        corners.sort_unstable();
        assert_eq!(corners, [0, 1, 2, 3]);
        let foot = [1000, 2000, 3000, 4000];
        let block = FsrBlock::from_foot(side, foot);
        assert_eq!(block.to_foot(side), foot);
        assert_eq!(FsrBlock::from_bytes(&block.to_bytes()).unwrap(), block);
    }
    let b = FsrBlock::from_foot(Side::Left, [0; 4]);
    assert_eq!((b.x, b.y), (fsr::NO_LOAD, fsr::NO_LOAD));
    assert!(FsrBlock::from_bytes(&[0; 11]).is_err());
    assert_eq!(usize::from(fsr::BULK_LENGTH), 36 - 26);
}

#[test]
fn fsr_centre_of_pressure_follows_the_mapping_decision() {
    // Our order: front-outer, front-inner, rear-inner, rear-outer.
    let only = |k: usize| {
        let mut f = [0u16; 4];
        f[k] = 5000;
        f
    };
    let xy = |side, k| {
        let b = FsrBlock::from_foot(side, only(k));
        (b.x, b.y)
    };
    // X grows outward on both feet; Y grows rearward on the left, forward on the right.
    assert_eq!(xy(Side::Left, 0), (254, 0));
    assert_eq!(xy(Side::Left, 1), (0, 0));
    assert_eq!(xy(Side::Left, 2), (0, 254));
    assert_eq!(xy(Side::Left, 3), (254, 254));
    assert_eq!(xy(Side::Right, 0), (254, 254));
    assert_eq!(xy(Side::Right, 1), (0, 254));
    assert_eq!(xy(Side::Right, 2), (0, 0));
    assert_eq!(xy(Side::Right, 3), (254, 0));
    // Even load: the centre.
    let b = FsrBlock::from_foot(Side::Right, [100; 4]);
    assert_eq!((b.x, b.y), (127, 127));
    // FSR1 of the left board is front-inner: register order in the block.
    assert_eq!(
        FsrBlock::from_foot(Side::Left, only(1)).fsr,
        [5000, 0, 0, 0]
    );
}

#[test]
fn bus_ids_and_addresses_are_the_reference_ones() {
    assert_eq!(
        (id::CM730, id::FSR_LEFT, id::FSR_RIGHT, id::BROADCAST),
        (200, 112, 111, 254)
    );
    assert_eq!(id::fsr(Side::Left), 112);
    assert_eq!(id::fsr(Side::Right), 111);
    assert_eq!((mx28::D_GAIN, mx28::I_GAIN, mx28::P_GAIN), (26, 27, 28));
    assert_eq!((mx28::GOAL_POSITION, mx28::PRESENT_POSITION), (30, 36));
    assert_eq!(
        (fsr::FSR1, fsr::FSR4, fsr::FSR_X, fsr::FSR_Y),
        (0x1A, 0x20, 0x22, 0x23)
    );
    assert_eq!((cm730::GYRO_Z, cm730::GYRO_X, cm730::ACCEL_Z), (38, 42, 48));
}

// ---- cycle ----

#[test]
fn cycle_sync_write_carries_gains_and_goals_for_twenty_servos() {
    let cmd = |j: JointId| {
        Some(ServoCommand {
            goal_ticks: 1000 + 10 * u16::from(j.dynamixel_id()),
            p_gain: 32,
            i_gain: 1,
            d_gain: 2,
        })
    };
    let i = goal_sync_write(&Joints::from_fn(cmd));
    let bytes = i.encode().unwrap();
    assert_eq!(&bytes[..6], &[0xFF, 0xFF, 0xFE, 144, 0x83, 26]);
    assert_eq!(bytes[6], 6);
    assert_eq!(bytes.len(), 148);
    let Instruction::SyncWrite(s) = decode_instruction(&bytes) else {
        panic!("not a SYNC_WRITE");
    };
    let entries: Vec<_> = s.entries().collect();
    assert_eq!(entries.len(), 20);
    for (k, (id, data)) in entries.into_iter().enumerate() {
        assert_eq!(usize::from(id), k + 1);
        let goal = 1000 + 10 * u16::from(id);
        let [l, h] = goal.to_le_bytes();
        assert_eq!(data, [2, 1, 32, 0, l, h]);
    }
}

#[test]
fn cycle_sync_write_leaves_out_disabled_servos_and_clamps() {
    let mut commands = Joints::splat(None);
    commands[JointId::HeadPan] = Some(ServoCommand {
        goal_ticks: 5000,
        p_gain: 255,
        i_gain: 0,
        d_gain: 0,
    });
    let Instruction::SyncWrite(s) = goal_sync_write(&commands) else {
        panic!("not a SYNC_WRITE");
    };
    let entries: Vec<_> = s.entries().collect();
    assert_eq!(entries, [(19, &[0, 0, 254, 0, 0xFF, 0x0F][..])]);
    // With every servo left out the packet is empty, and still reads back.
    let none = goal_sync_write(&Joints::splat(None));
    assert_eq!(none.wire_len(), 8);
    assert_eq!(decode_instruction(&none.encode().unwrap()), none);
}

#[test]
fn darwin_cycle_fits_five_milliseconds() {
    let b = darwin_cycle_budget();
    // SYNC_WRITE 4 + 144, BULK_READ 4 + 12; replies 6 + 30, 6 + 10, 6 + 10.
    assert_eq!(b.bytes_written, 148 + 16);
    assert_eq!(b.bytes_read, 36 + 16 + 16);
    assert_eq!(b.return_delay_us, 0.0);
    assert!((b.total_us - 2320.0).abs() < 1e-9);
    assert!(b.total_us < 0.5 * 5000.0, "{b:?}");
    // The factory return delay (250 → 500 µs per device) would eat most of the margin.
    let slow = cycle_budget(
        &goal_sync_write(&Joints::splat(None)),
        &sensor_bulk_items(),
        500.0,
    );
    assert_eq!(slow.bytes_written, 8 + 16);
    assert!((slow.total_us - (92.0 * 10.0 + 1500.0)).abs() < 1e-9);
}

// ---- the host's end ----

mod host {
    use std::collections::VecDeque;
    use std::io::{self, Read, Write};
    use std::time::{Duration, Instant};

    use super::super::cycle::{robot_bulk_read, robot_cycle_budget};
    use super::super::host::{BusPort, Expect, Host, LinkError, ReplyFault};
    use super::super::protocol::{ErrorBits, Instruction, StatusPacket};

    /// A port that gives canned bytes, then times out (or ends, or fails).
    struct FakePort {
        input: VecDeque<u8>,
        written: Vec<u8>,
        then: Option<io::Error>,
    }

    impl FakePort {
        fn new(input: Vec<u8>) -> FakePort {
            FakePort {
                input: input.into(),
                written: Vec::new(),
                then: None,
            }
        }
    }

    impl Read for FakePort {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            if self.input.is_empty() {
                return match self.then.take() {
                    Some(e) => Err(e),
                    None => {
                        std::thread::sleep(Duration::from_millis(1));
                        Err(io::Error::new(io::ErrorKind::TimedOut, "timed out"))
                    }
                };
            }
            // A few bytes at a time, as a serial port delivers them.
            let n = buf.len().min(self.input.len()).min(7);
            for b in buf.iter_mut().take(n) {
                *b = self.input.pop_front().unwrap_or(0);
            }
            Ok(n)
        }
    }

    impl Write for FakePort {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            self.written.extend_from_slice(buf);
            Ok(buf.len())
        }

        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl BusPort for FakePort {}

    fn status(id: u8, error: ErrorBits, params: Vec<u8>) -> Vec<u8> {
        StatusPacket { id, error, params }.encode().unwrap()
    }

    fn expect_tick() -> Vec<Expect> {
        [(200, 30), (112, 10), (111, 10), (13, 2)]
            .map(|(id, params)| Expect { id, params })
            .to_vec()
    }

    #[test]
    fn answers_are_matched_in_order_through_garbage_and_bad_checksums() {
        let mut input = vec![0x00, 0xFF, 0x13];
        input.extend(status(200, ErrorBits::empty(), vec![1; 30]));
        let mut bad = status(112, ErrorBits::empty(), vec![2; 10]);
        if let Some(c) = bad.last_mut() {
            *c = !*c;
        }
        input.extend(bad);
        input.extend([0xAA, 0x55]);
        input.extend(status(111, ErrorBits::empty(), vec![3; 10]));
        input.extend(status(13, ErrorBits::OVERLOAD, vec![0, 8]));
        let mut host = Host::new(FakePort::new(input), Duration::from_millis(50));
        let bulk = robot_bulk_read(Some(13));
        let x = host.exchange(&[&bulk], &expect_tick(), None).unwrap();
        assert_eq!(x.replies[0].as_ref().unwrap().params, vec![1; 30]);
        assert_eq!(x.replies[1], Err(ReplyFault::Checksum));
        assert_eq!(x.replies[2].as_ref().unwrap().params, vec![3; 10]);
        assert_eq!(x.replies[3].as_ref().unwrap().error, ErrorBits::OVERLOAD);
        // The garbage (3 + 2) and the corrupted packet's 16 bytes, which the decoder skips.
        assert_eq!(x.stray_bytes, 3 + 16 + 2);
        assert_eq!(x.bytes_written, bulk.wire_len());
        assert_eq!(host.into_port().written, bulk.encode().unwrap());
    }

    #[test]
    fn a_later_answer_ends_the_wait_for_an_earlier_one() {
        let mut input = status(112, ErrorBits::empty(), vec![2; 10]);
        input.extend(status(111, ErrorBits::empty(), vec![3; 10]));
        input.extend(status(13, ErrorBits::empty(), vec![0, 8]));
        // A margin far beyond the test's patience: only the order of the answers ends it early.
        let mut host = Host::new(FakePort::new(input), Duration::from_secs(5));
        let start = Instant::now();
        let x = host
            .exchange(&[&robot_bulk_read(Some(13))], &expect_tick(), None)
            .unwrap();
        assert!(start.elapsed() < Duration::from_secs(1));
        assert_eq!(x.replies[0], Err(ReplyFault::Timeout));
        assert!(x.replies[1..].iter().all(Result::is_ok));
        // The last one missing: the wait lasts until the deadline (wire time + margin) only.
        let mut host = Host::new(FakePort::new(Vec::new()), Duration::from_millis(20));
        let start = Instant::now();
        let x = host
            .exchange(
                &[&Instruction::Ping { id: 1 }],
                &[Expect { id: 1, params: 0 }],
                None,
            )
            .unwrap();
        let waited = start.elapsed();
        assert!(waited >= Duration::from_millis(20) && waited < Duration::from_millis(500));
        assert_eq!(x.replies, vec![Err(ReplyFault::Timeout)]);
    }

    #[test]
    fn a_port_that_is_gone_is_an_error_not_a_timeout() {
        for (e, gone) in [
            (io::Error::new(io::ErrorKind::BrokenPipe, "hang-up"), true),
            (io::Error::from_raw_os_error(6), true), // ENXIO
            (io::Error::from_raw_os_error(5), true), // EIO
            (io::Error::new(io::ErrorKind::InvalidInput, "bad"), false),
        ] {
            let mut port = FakePort::new(Vec::new());
            port.then = Some(e);
            let mut host = Host::new(port, Duration::from_millis(50));
            let r = host.request(&Instruction::Ping { id: 200 }, 0);
            match r {
                Err(LinkError::Gone { .. }) => assert!(gone),
                Err(LinkError::Io { .. }) => assert!(!gone),
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn the_robot_cycle_fits_five_milliseconds_with_margin() {
        let b = robot_cycle_budget();
        assert_eq!(b.bytes_written + b.bytes_read, 243);
        assert!((b.total_us - 2430.0).abs() < 1e-9);
    }
}
