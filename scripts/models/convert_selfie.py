#!/usr/bin/env python3
"""Converts MediaPipe's selfie segmentation .tflite (person matte) to ONNX that stock tract runs.

tf2onnx 1.17.0 (opset 13) converts every op of these models but two, which it leaves in the graph
as unknown nodes:
  - HARD_SWISH (11 of them): ONNX has HardSwish only from opset 14; it is written here as
    x * HardSigmoid(x; alpha = 1/6, beta = 1/2), the same function (x * relu6(x + 3) / 6);
  - MediaPipe's custom op Convolution2DTransposeBias (the last layer, before the final LOGISTIC):
    a transposed convolution, kernel 2x2, stride 2, SAME padding (options 01000000 02000000
    02000000: padding SAME, stride_w 2, stride_h 2), plus a bias. With a 2x2 kernel at stride 2
    SAME needs no padding. It is written as ONNX ConvTranspose (NCHW, between two Transposes),
    with the op's own weights: TFLite's OHWI kernel [1, 2, 2, 16] becomes ONNX's [16, 1, 2, 2]
    (no flip: both compute out[o, s*y + ky, s*x + kx] += in[i, y, x] * w[o, ky, kx, i]).
The weights and every other op are left as tf2onnx wrote them. The output stays the model's own:
the person's probability (the LOGISTIC after the transposed convolution), NHWC [1, H, W, 1].

usage: convert_selfie.py IN.tflite OUT.onnx
"""
import sys

import numpy as np
import onnx
import tf2onnx
from onnx import helper, numpy_helper


def convert(src, dst):
    model, _ = tf2onnx.convert.from_tflite(src, opset=13)
    g = model.graph
    inits = {i.name: i for i in g.initializer}
    nodes = []
    n_swish = n_tconv = 0
    for n in g.node:
        if n.op_type == "HardSwish" and n.domain == "":
            x, y = n.input[0], n.output[0]
            nodes.append(helper.make_node("HardSigmoid", [x], [y + "__hsig"], alpha=1.0 / 6.0,
                                          beta=0.5, name=n.name + "__hsig"))
            nodes.append(helper.make_node("Mul", [x, y + "__hsig"], [y], name=n.name + "__mul"))
            n_swish += 1
        elif n.op_type == "TFL_Convolution2DTransposeBias":
            x, k, b = n.input
            kernel = numpy_helper.to_array(inits[k])  # OHWI
            bias = numpy_helper.to_array(inits[b])
            assert kernel.shape[1:3] == (2, 2), kernel.shape
            w = np.ascontiguousarray(kernel.transpose(3, 0, 1, 2)).astype(np.float32)  # I O H W
            wn, bn = n.name + "__W", n.name + "__B"
            g.initializer.extend([numpy_helper.from_array(w, wn),
                                  numpy_helper.from_array(bias.astype(np.float32), bn)])
            y = n.output[0]
            nodes += [
                helper.make_node("Transpose", [x], [y + "__nchw"], perm=[0, 3, 1, 2]),
                helper.make_node("ConvTranspose", [y + "__nchw", wn, bn], [y + "__tconv"],
                                 kernel_shape=[2, 2], strides=[2, 2], pads=[0, 0, 0, 0],
                                 name=n.name + "__tconv"),
                helper.make_node("Transpose", [y + "__tconv"], [y], perm=[0, 2, 3, 1]),
            ]
            n_tconv += 1
        else:
            nodes.append(n)
    assert n_swish == 11 and n_tconv == 1, (n_swish, n_tconv)
    del g.node[:]
    g.node.extend(nodes)
    # drop initializers nothing reads any more (the custom op's NHWC copies)
    used = {i for n in g.node for i in n.input}
    keep = [i for i in g.initializer if i.name in used]
    del g.initializer[:]
    g.initializer.extend(keep)
    del model.opset_import[:]
    model.opset_import.extend([helper.make_opsetid("", 13)])
    onnx.checker.check_model(model, full_check=True)
    onnx.save(model, dst)


if __name__ == "__main__":
    convert(sys.argv[1], sys.argv[2])
