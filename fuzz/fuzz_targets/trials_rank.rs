#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| rb2_fuzz::trials_rank(data));
