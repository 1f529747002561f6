//! `companion run --config` TOML (`CompanionConfig::from_toml`) and the MAVLink signing key file
//! parser. Invariants: an accepted config validates again and survives a TOML round trip unchanged;
//! an accepted key file is exactly 64 hex characters after trimming.
#![no_main]
use fafp_runtime::config::{parse_signing_key, CompanionConfig};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(k) = parse_signing_key(data) {
        let t = std::str::from_utf8(data).unwrap().trim_matches(|c: char| c.is_ascii_whitespace());
        assert_eq!(t.len(), 64);
        let hex: String = k.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(hex, t.to_ascii_lowercase());
    }
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(c) = CompanionConfig::from_toml(text) {
        c.validate().expect("accepted config fails its own validation");
        let again = toml::to_string(&c).expect("accepted config serialises");
        let back = CompanionConfig::from_toml(&again).expect("serialised config parses");
        assert_eq!(back, c, "config changed in a TOML round trip");
    }
});
