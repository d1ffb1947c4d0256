//! The settings users write: counting settings YAML (`--config`) and the `--detector` grammar with its
//! key tables.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = truss_count::CountConfig::from_yaml_str(text);
    let _ = text.parse::<truss_detect::DetectorSpec>();
});
