#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| rb2_fuzz::board_reply(data));
