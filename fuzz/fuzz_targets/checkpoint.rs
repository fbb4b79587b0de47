#![no_main]
//! The checkpoint reader must turn every input into a run state or an error value, and a state
//! that passes validation must step without a panic.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    // Nearly every mutation fails the checksum; inputs with an odd first byte get a correct
    // header, so that decoding and validation see them.
    let sealed;
    let bytes = if mode & 1 == 1 {
        sealed = fivefold::io::checkpoint::seal(*b"RUN_", rest);
        &sealed[..]
    } else {
        rest
    };
    if let Ok(mut state) = fivefold::run::resume_bytes("fuzz.bin", bytes) {
        for _ in 0..3 {
            if !matches!(state.advance(), Ok(true)) {
                break;
            }
        }
    }
});
