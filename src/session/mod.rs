//! The session layer between the readers and the commands: an input as plain values, read,
//! cropped and evaluated. The CLI parses its flags into these types; the Python package can
//! build them itself.

pub mod input;
