#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| host_sim_fuzz::urdf(data));
