#![no_main]
libfuzzer_sys::fuzz_target!(init: ringaug_fuzz::warm_up_range_image(), |data: &[u8]| ringaug_fuzz::range_image(data));
