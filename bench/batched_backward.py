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
CL = torch.channels_last
LAYERS = [  # name, in channels, out channels, kernel, stride, input height/width (Figure 5)
    ("conv1", 4, 64, 8, 4, 84), ("conv2", 64, 64, 4, 2, 20), ("conv3", 64, 64, 3, 1, 9)]
WEIGHT, INPUT = [False, True, True], [True, False, False]  # output masks: (input, weight, bias)


def timeit(f, n=30):
    """Median of 5 repeats of n calls, ms per call, after 3 warm-up calls."""
    for _ in range(3):
        f()
    times = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(n):
            f()
        times.append((time.perf_counter() - start) / n)
    return sorted(times)[2] * 1e3


def backward(grad_out, x, w, stride, mask):
    return torch.ops.aten.convolution_backward(grad_out, x, w, [w.shape[0]], [stride, stride],
                                               [0, 0], [1, 1], False, [0, 0], 1, mask)


def stacked(a, dim):
    return torch.cat([a, a], dim).contiguous(memory_format=CL)


total_two = total_one = 0
for name, cin, cout, k, st, hw in LAYERS:
    x = torch.randn(32, cin, hw, hw).contiguous(memory_format=CL)
    w = torch.randn(cout, cin, k, k).contiguous(memory_format=CL)
    go = torch.randn_like(torch.nn.functional.conv2d(x, w, stride=st)).contiguous(memory_format=CL)
    # Stacked once, outside the timing: a fused backward would write both losses' gradients
    # into one buffer in the first place.
    go_ch, w_ch, go_n, x_n = stacked(go, 1), stacked(w, 0), stacked(go, 0), stacked(x, 0)
    two = timeit(lambda: (backward(go, x, w, st, WEIGHT), backward(go, x, w, st, WEIGHT)))
    one = timeit(lambda: backward(go_ch, x, w_ch, st, WEIGHT))
    line = f"{name}: weight grads 2 x {cout} ch {two:.3f} ms, 1 x {2 * cout} ch {one:.3f} ms"
    total_two += two
    total_one += one
    if name != "conv1":  # conv1's input is the frame: no input gradient
        two = timeit(lambda: (backward(go, x, w, st, INPUT), backward(go, x, w, st, INPUT)))
        one = timeit(lambda: backward(go_n, x_n, w, st, INPUT))
        line += f"; input grads 2 x batch 32 {two:.3f} ms, 1 x batch 64 {one:.3f} ms"
        total_two += two
        total_one += one
    print(line)
print(f"conv backward of both losses: two calls {total_two:.3f} ms, one call {total_one:.3f} ms "
      f"({total_two / total_one:.2f}x)")
