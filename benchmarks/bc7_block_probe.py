"""Does each GPU BC7 preset write the blocks it measured, on this driver?

The open `best` bug of branch i29b (blocks whose decoded error is not the kernel's own) was seen
on lavapipe; this prints, per preset and setting, how many blocks of the generated corpus
decode (texture2ddecoder) to another error than the kernel reported, and the RGB PSNR per
image. ``PYTHONPATH=SRC:TREE python benchmarks/bc7_block_probe.py [SIZE]``.
"""

from __future__ import annotations

import copy
import json
import math
import sys
import time

import numpy as np
import texture2ddecoder

from benchmarks.texture_corpus import generated
from iblkit.codecs import bc7_gpu
from iblkit.gpu import get_context

#: (preset, settings changed): the presets, then the settings that showed the bug on lavapipe
CASES = [("fast", {}), ("default", {}), ("best", {}), ("best", {"finalists": 3, "refine": 1}),
         ("default", {"finalists": 4}), ("default", {"refine": 2})]


def to_blocks(a: np.ndarray) -> np.ndarray:
    h, w = a.shape[:2]
    return a.reshape(h // 4, 4, w // 4, 4, 4).transpose(0, 2, 1, 3, 4).reshape(-1, 16, 4)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return math.inf if mse == 0 else 10 * math.log10(255**2 / mse)


def main() -> None:
    size = int(sys.argv[1]) if len(sys.argv) > 1 else 256
    ctx = get_context()
    images = [c for c in generated(size) if c.kind == "color"]
    presets = copy.deepcopy(bc7_gpu.GPU_QUALITY)
    for quality, changed in CASES:
        bc7_gpu.GPU_QUALITY.clear()
        bc7_gpu.GPU_QUALITY.update(copy.deepcopy(presets))
        bc7_gpu.GPU_QUALITY[quality].update(changed)
        start = time.perf_counter()
        datas, errs = bc7_gpu.encode_bc7_detailed(ctx, [c.rgba for c in images], quality=quality)
        seconds = time.perf_counter() - start
        bad = total = 0
        rgb = []
        for image, data, err in zip(images, datas, errs, strict=True):
            h, w = image.rgba.shape[:2]
            got = np.frombuffer(texture2ddecoder.decode_bc7(data, w, h), np.uint8)
            got = got.reshape(h, w, 4)[..., [2, 1, 0, 3]]
            d = to_blocks(image.rgba).astype(np.int64) - to_blocks(got)
            sse = np.sum(d * d, axis=(1, 2))
            bad += int((~np.isclose(np.asarray(err)[:sse.size], sse, rtol=1e-5)).sum())
            total += sse.size
            rgb.append(round(psnr(image.rgba[..., :3], got[..., :3]), 2))
        print(json.dumps({"quality": quality, "changed": changed, "bad_blocks": bad,
                          "blocks": total, "seconds": round(seconds, 2), "rgb_psnr": rgb}),
              flush=True)


if __name__ == "__main__":
    main()
