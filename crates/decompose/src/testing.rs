//! Inputs for the unit tests that check the fast kernels against their direct definitions.

/// A 64-bit LCG (Knuth's MMIX constants) returning its top 31 bits: random enough inputs,
/// the same on every machine.
pub(crate) fn lcg(seed: u64) -> impl FnMut() -> u64 {
    let mut x = seed;
    move || {
        x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        x >> 33
    }
}

/// A `w × h` image of random colours from `next`.
pub(crate) fn random_image(w: usize, h: usize, next: &mut impl FnMut() -> u64) -> image::RgbImage {
    image::RgbImage::from_fn(w as u32, h as u32, |_, _| {
        image::Rgb([(next() % 256) as u8, (next() % 256) as u8, (next() % 256) as u8])
    })
}
