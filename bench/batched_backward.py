#!/usr/bin/python3
"""Would one call per conv layer for both losses' torso backward passes beat two calls?

The two-Adam C-DACN update backpropagates the shared torso once per loss (docs/design.md). The
same FLOPs can be run as one larger call per layer: weight gradients with both losses'
output gradients stacked along the output channels (128 instead of 64, against the weight
stacked the same way), input gradients with them stacked along the batch (64 instead of 32).
This times both ways with the oneDNN kernels LibTorch uses (aten::convolution_backward,
channels-last, 1 thread; docs/benchmarks.md, "What the remaining bars would take").
Run with glibc keeping freed memory, as the C++ does:
  MALLOC_MMAP_THRESHOLD_=33554432 MALLOC_TRIM_THRESHOLD_=1073741824 /usr/bin/python3 bench/batched_backward.py
"""
import time

import torch
torch.set_num_threads(1)
cl = torch.channels_last
layers = [  # (in_ch, out_ch, k, stride, in_hw)
    ("conv1", 4, 64, 8, 4, 84), ("conv2", 64, 64, 4, 2, 20), ("conv3", 64, 64, 3, 1, 9)]
def timeit(f, n=30):
    for _ in range(3): f()
    best = []
    for _ in range(5):
        s = time.perf_counter()
        for _ in range(n): f()
        best.append((time.perf_counter() - s) / n)
    return sorted(best)[2] * 1e3
tot_sep = tot_bat = 0
for name, cin, cout, k, st, hw in layers:
    x = torch.randn(32, cin, hw, hw).contiguous(memory_format=cl)
    w = torch.randn(cout, cin, k, k).contiguous(memory_format=cl)
    y = torch.nn.functional.conv2d(x, w, stride=st)
    go = torch.randn_like(y).contiguous(memory_format=cl)
    go2 = torch.cat([go, go], 1).contiguous(memory_format=cl)
    w2 = torch.cat([w, w], 0).contiguous(memory_format=cl)
    x2 = torch.cat([x, x], 0).contiguous(memory_format=cl)
    gob = torch.cat([go, go], 0).contiguous(memory_format=cl)
    cb = torch.ops.aten.convolution_backward
    def wsep(): cb(go, x, w, [cout], [st, st], [0, 0], [1, 1], False, [0, 0], 1, [False, True, True]); cb(go, x, w, [cout], [st, st], [0, 0], [1, 1], False, [0, 0], 1, [False, True, True])
    def wbat(): cb(go2, x, w2, [2 * cout], [st, st], [0, 0], [1, 1], False, [0, 0], 1, [False, True, True])
    def isep(): cb(go, x, w, [cout], [st, st], [0, 0], [1, 1], False, [0, 0], 1, [True, False, False]); cb(go, x, w, [cout], [st, st], [0, 0], [1, 1], False, [0, 0], 1, [True, False, False])
    def ibat(): cb(gob, x2, w, [cout], [st, st], [0, 0], [1, 1], False, [0, 0], 1, [True, False, False])
    a, b = timeit(wsep), timeit(wbat)
    line = f"{name}: weight grads 2 x 64 ch {a:.3f} ms, 1 x 128 ch {b:.3f} ms"
    tot_sep += a; tot_bat += b
    if name != "conv1":
        c, d = timeit(isep), timeit(ibat)
        line += f"; input grads 2 x batch 32 {c:.3f} ms, 1 x batch 64 {d:.3f} ms"
        tot_sep += c; tot_bat += d
    print(line)
print(f"conv backward of both losses: separate {tot_sep:.3f} ms, batched {tot_bat:.3f} ms ({tot_sep/tot_bat:.2f}x)")
