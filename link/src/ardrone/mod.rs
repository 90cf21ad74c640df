//! The Parrot AR.Drone 2.0 protocol (`spec/ardrone.md`): AT commands out (`at`), the
//! emulator's parser of them (`parse`), navdata in and out (`navdata`), and the frame and unit
//! conversions between the drone and us (`frame`), and the drone's own behaviour for the
//! emulator (`drone`) and its sockets (`emulator`); `session` is the client's state machine,
//! failsafes and dead reckoning. Pure encoding and decoding; the UDP client
//! and the emulator build on it.

pub mod at;
pub mod drone;
pub mod emulator;
pub mod frame;
pub mod navdata;
pub mod parse;
pub mod session;
