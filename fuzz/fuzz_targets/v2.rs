#![no_main]
libfuzzer_sys::fuzz_target!(init: ringaug_fuzz::warm_up_v2(), |data: &[u8]| ringaug_fuzz::v2(data));
