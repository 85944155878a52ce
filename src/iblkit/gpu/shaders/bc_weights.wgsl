// The BC6H/BC7 interpolation weights (of 64) for 2-, 3- and 4-bit indices. Include with
// `//!include bc_weights`.
//
// The format's tables are floor((64 i + top / 2) / top), top = 2^bits - 1; computed here, not
// looked up: a constant array indexed by a variable is copied into each call's local memory by
// some compilers (lavapipe: BC7 `default` ran 3.5x faster without them, same bytes;
// docs/benchmarks.md, *NVIDIA H100, 2026-12-25*).
// Exact: each reciprocal below rounds up and 64 i + top / 2 < 2^10 (tests compare with the
// tables of the format).
fn bc_weight(bits: u32, i: u32) -> u32 {
    return u32(bc_weight_f(bits, f32(i)));
}

// The same weight of index i (an integer-valued float) as a float: no conversion between
// integers and floats, which NVIDIA GPUs run at an eighth of their float rate.
fn bc_weight_f(bits: u32, i: f32) -> f32 {
    let r = select(select(0.06666667, 0.14285715, bits == 3u), 0.33333334, bits == 2u);
    let half = select(select(7.0, 3.0, bits == 3u), 1.0, bits == 2u);  // top / 2
    return floor((64.0 * i + half) * r);
}
