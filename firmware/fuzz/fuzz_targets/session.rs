#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| star_firmware_fuzz::session(data));
