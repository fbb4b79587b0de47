#![no_main]
//! The LAMMPS dump reader must turn every input into frames or an error value.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(frames) = fivefold::io::dump::parse_dump("fuzz.dump", data) {
        // Every frame's per-atom arrays agree in length.
        for f in &frames {
            let n = f.ids.len();
            assert_eq!(f.types.len(), n);
            assert_eq!(f.positions.len(), n);
            assert_eq!(f.radii.len(), n);
            for v in [&f.velocities, &f.omegas, &f.forces].into_iter().flatten() {
                assert_eq!(v.len(), n);
            }
        }
    }
});
