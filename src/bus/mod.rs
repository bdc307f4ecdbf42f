//! The DARwIn-OP's serial bus: Dynamixel protocol 1.0 (darwin-op.md §2.7), the control tables of
//! the CM-730, MX-28 and FSR boards (§2.6, §2.8, §2.9), and a software bus that answers like the
//! real one (SPEC §4, the bus emulator).
