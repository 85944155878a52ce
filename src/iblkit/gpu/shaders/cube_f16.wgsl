// Round-to-nearest-even onto the half-float grid before an rgba16float store. Drivers may
// convert f32 -> f16 toward zero (lavapipe does), which biases every texel by -1/2 ulp and
// makes the box-filtered mips disagree with an exact reference; a value already on the grid
// converts exactly under any rounding mode.
fn f16_nearest(x: f32) -> f32 {
    if abs(x) < 6.103515625e-05 {
        // subnormal half floats: a fixed step of 2^-24 (round() is round-half-to-even)
        return round(x * 16777216.0) / 16777216.0;
    }
    let b = bitcast<u32>(x);
    return bitcast<f32>((b + 0xFFFu + ((b >> 13u) & 1u)) & 0xFFFFE000u);
}

fn f16_nearest4(v: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(f16_nearest(v.x), f16_nearest(v.y), f16_nearest(v.z), f16_nearest(v.w));
}
