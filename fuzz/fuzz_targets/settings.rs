#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| ringaug_fuzz::settings(data));
