"""Let the NanoTrack v2 model files take a search region of any size, and join them.

The published files fix the search at 255 px: the backbone declares its input as
1 x 3 x 255 x 255 (ONNX Runtime holds to it), and the head reshapes its correlation
to 16 x 16 cells with a constant. This writes copies where the backbone's input sides
are free and the head's reshape takes its sides from the search features it is given.
No weight and no other operation changes: at 255 px the copies give the originals'
outputs to float rounding (ONNX Runtime picks its kernels by the shapes it knows;
checked here, about 1e-6 of the outputs' range). It also writes the two joined into
one file (the search's features go straight from the backbone into the head), which
sketchpilot runs on each frame: one call into ONNX Runtime instead of two.

sketchpilot ships the copies this made (sketchpilot/vision/models, see NOTICE there).
It needs the `onnx` package, which sketchpilot itself does not:

    pip install onnx
    python scripts/nanotrack_any_size.py ORIGINAL_FOLDER OUT_FOLDER
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
from onnx import compose, helper, numpy_helper

BACKBONE = "nanotrack_backbone_sim.onnx"
HEAD = "nanotrack_head_sim.onnx"
SEARCH = "nanotrack_search_sim.onnx"
# The head's reshape of its correlation back to cells: (1, -1, 16, 16) in the original.
CELLS_SHAPE = "/corr_pw_reg/Constant_2_output_0"


# The template's features both checks feed the head (any values do: the two ways must agree).
TEMPLATE = np.random.default_rng(0).standard_normal((1, 48, 8, 8)).astype(np.float32)


def _free_sides(graph: onnx.GraphProto, values: list[onnx.ValueInfoProto]) -> None:
    """Leave these inputs' or outputs' height and width free (and drop the shapes the
    file inferred inside, which followed the fixed ones)."""
    for value in values:
        dims = value.type.tensor_type.shape.dim
        dims[2].dim_param = f"{value.name}_height"
        dims[3].dim_param = f"{value.name}_width"
    del graph.value_info[:]


def free_backbone(model: onnx.ModelProto) -> None:
    """Leave the input's and the output's height and width free."""
    _free_sides(model.graph, [*model.graph.input, *model.graph.output])


def free_head(model: onnx.ModelProto) -> None:
    """Reshape the correlation to the search features' own height and width."""
    graph = model.graph
    search = graph.input[1].name
    kept = [i for i in graph.initializer if i.name != CELLS_SHAPE]
    if len(kept) != len(graph.initializer) - 1:
        raise SystemExit(f"{HEAD}: no initializer {CELLS_SHAPE}; not the expected file")
    del graph.initializer[:]
    graph.initializer.extend(kept)
    graph.initializer.extend(
        [
            numpy_helper.from_array(np.array([1, -1], np.int64), "cells/lead"),
            numpy_helper.from_array(np.array([2], np.int64), "cells/from"),
            numpy_helper.from_array(np.array([4], np.int64), "cells/to"),
        ]
    )
    nodes = [
        helper.make_node("Shape", [search], ["cells/search_shape"]),
        helper.make_node(
            "Slice", ["cells/search_shape", "cells/from", "cells/to"], ["cells/sides"]
        ),
        helper.make_node("Concat", ["cells/lead", "cells/sides"], [CELLS_SHAPE], axis=0),
    ]
    for node in reversed(nodes):
        graph.node.insert(0, node)
    _free_sides(graph, [*graph.input[1:], *graph.output])


def joined(backbone: onnx.ModelProto, head: onnx.ModelProto) -> onnx.ModelProto:
    """Backbone and head as one model: inputs the search patch and the template's
    features (named as in the two files), outputs the head's."""
    b = compose.add_prefix(backbone, "backbone/")
    h = compose.add_prefix(head, "head/")
    model = compose.merge_models(b, h, io_map=[(b.graph.output[0].name, h.graph.input[1].name)])
    names = {
        b.graph.input[0].name: backbone.graph.input[0].name,
        h.graph.input[0].name: head.graph.input[0].name,
        **{o.name: o.name.removeprefix("head/") for o in h.graph.output},
    }
    for value in (*model.graph.input, *model.graph.output):
        value.name = names[value.name]
    for node in model.graph.node:
        node.input[:] = [names.get(i, i) for i in node.input]
        node.output[:] = [names.get(o, o) for o in node.output]
    return model


def _outputs(backbone: Path, head: Path, patch: np.ndarray) -> list[np.ndarray]:
    cpu = ["CPUExecutionProvider"]
    b = ort.InferenceSession(str(backbone), providers=cpu)
    h = ort.InferenceSession(str(head), providers=cpu)
    features = b.run(None, {"input": patch})[0]
    names = [i.name for i in h.get_inputs()]
    return [features, *h.run(None, {names[0]: TEMPLATE, names[1]: features})]


def _joined_outputs(search: Path, patch: np.ndarray) -> list[np.ndarray]:
    s = ort.InferenceSession(str(search), providers=["CPUExecutionProvider"])
    names = [i.name for i in s.get_inputs()]
    return list(s.run(None, {names[0]: patch, names[1]: TEMPLATE}))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("original", type=Path, help="folder with the published files")
    parser.add_argument("out", type=Path, help="folder to write the copies to")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    backbone = onnx.load(str(args.original / BACKBONE))
    free_backbone(backbone)
    head = onnx.load(str(args.original / HEAD))
    free_head(head)
    search = joined(backbone, head)
    for name, model in ((BACKBONE, backbone), (HEAD, head), (SEARCH, search)):
        onnx.checker.check_model(model)
        onnx.save(model, str(args.out / name))
    patch = np.random.default_rng(1).uniform(0, 255, (1, 3, 255, 255)).astype(np.float32)
    before = _outputs(args.original / BACKBONE, args.original / HEAD, patch)
    after = _outputs(args.out / BACKBONE, args.out / HEAD, patch)
    for old, new in zip(before, after, strict=True):
        if old.shape != new.shape or not np.allclose(old, new, rtol=1e-5, atol=1e-4):
            raise SystemExit("the copies do not give the originals' outputs at 255 px")
    worst = max(float(np.abs(old - new).max()) for old, new in zip(before, after, strict=True))
    together = _joined_outputs(args.out / SEARCH, patch)
    if not all(np.array_equal(a, b) for a, b in zip(after[1:], together, strict=True)):
        raise SystemExit("the joined file does not give the two files' outputs")
    small = _outputs(args.out / BACKBONE, args.out / HEAD, patch[:, :, :223, :223])
    print(
        f"written to {args.out}; at 255 px at most {worst:.1e} from the originals; "
        f"at 223 px: {[o.shape for o in small]}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
