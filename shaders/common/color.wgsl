// Linear to sRGB transfer function (IEC 61966-2-1), for kernels that write 8-bit images by
// compute (storage textures and packed buffers have no sRGB formats).
fn srgb(c: f32) -> f32 {
    let x = clamp(c, 0.0, 1.0);
    if (x <= 0.0031308) {
        return 12.92 * x;
    }
    return 1.055 * pow(x, 1.0 / 2.4) - 0.055;
}
