#![no_main]
libfuzzer_sys::fuzz_target!(init: ringaug_fuzz::warm_up_db(), |data: &[u8]| ringaug_fuzz::db(data));
