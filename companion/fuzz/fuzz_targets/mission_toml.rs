//! Mission TOML (`fafp_core::mission::Mission::from_toml`, what `companion run --mission` and
//! `companion scene` read). Invariants: an accepted mission validates again and survives a TOML round
//! trip unchanged.
#![no_main]
use fafp_core::mission::Mission;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(m) = Mission::from_toml(text) {
        m.validate().expect("accepted mission fails its own validation");
        let again = toml::to_string(&m).expect("accepted mission serialises");
        let back = Mission::from_toml(&again).expect("serialised mission parses");
        assert_eq!(back, m, "mission changed in a TOML round trip");
    }
});
