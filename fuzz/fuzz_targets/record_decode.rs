#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| rb2_fuzz::record_decode(data));
