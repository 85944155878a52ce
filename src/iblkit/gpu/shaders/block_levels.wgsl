// The flat block list of the texture encoders (codecs/gpu_levels.py: `LEVEL`, one record per
// level of every chain in a dispatch). Include with `//!include block_levels` and declare the
// table binding yourself, e.g.
//   @group(0) @binding(2) var<storage, read> levels: array<Level>;

// One level: its first block, width in blocks, size in texels, and first texel (u32 word) in
// the encoder's source buffer.
struct Level {
    first: u32,
    bw: u32,
    width: u32,
    height: u32,
    texels: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

// The level of block g among the first `count` levels: the last one starting at or before g.
fn block_level(g: u32, count: u32) -> u32 {
    var lo = 0u;
    var hi = count - 1u;
    while lo < hi {
        let mid = (lo + hi + 1u) / 2u;
        if levels[mid].first <= g { lo = mid; } else { hi = mid - 1u; }
    }
    return lo;
}
