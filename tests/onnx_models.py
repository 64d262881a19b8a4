"""Small ONNX models written with ``onnx.helper``, as someone outside timegen would export
them: a linear CartPole policy (logits or integer actions), a Box policy, a recurrent one
with a counter as its state, and broken ones."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from onnx import TensorProto, helper, numpy_helper

OPSET = 17
"""An opset every onnxruntime of the last years runs."""
IR_VERSION = 8


def _value(name: str, dims: Sequence[int | str], elem: int = TensorProto.FLOAT):
    return helper.make_tensor_value_info(name, elem, list(dims))


def save(path: Path, nodes, inputs, outputs, initializers=()) -> Path:
    """Write a one-graph model (no checker: broken models are written on purpose)."""
    graph = helper.make_graph(nodes, "policy", inputs, outputs, list(initializers))
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    model.ir_version = IR_VERSION
    path.write_bytes(model.SerializeToString())
    return path


def linear_logits(path: Path, gains: Sequence[float], obs_dim: int = 4) -> Path:
    """``logits = obs @ W`` with ``W[:, 0] = 0``, ``W[:, 1] = gains``: argmax is action 1
    exactly when ``gains · obs > 0`` (a tie picks 0), the ``push right`` controller."""
    weights = np.zeros((obs_dim, 2), np.float32)
    weights[:, 1] = gains
    return save(path, [helper.make_node("MatMul", ["obs", "W"], ["logits"])],
                [_value("obs", ["batch", obs_dim])], [_value("logits", ["batch", 2])],
                [numpy_helper.from_array(weights, "W")])  # fmt: skip


def linear_actions(path: Path, gains: Sequence[float]) -> Path:
    """The same controller with integer actions ``[batch]`` (an ArgMax in the graph)."""
    weights = np.zeros((4, 2), np.float32)
    weights[:, 1] = gains
    nodes = [helper.make_node("MatMul", ["obs", "W"], ["logits"]),
             helper.make_node("ArgMax", ["logits"], ["action"], axis=1, keepdims=0)]  # fmt: skip
    return save(path, nodes, [_value("obs", ["batch", 4])],
                [_value("action", ["batch"], TensorProto.INT64)],
                [numpy_helper.from_array(weights, "W")])  # fmt: skip


def box_policy(path: Path, weights: np.ndarray) -> Path:
    """``actions = obs @ weights``, float ``[batch, act_dim]`` (Box)."""
    obs_dim, act_dim = weights.shape
    return save(path, [helper.make_node("MatMul", ["obs", "W"], ["action"])],
                [_value("obs", ["batch", obs_dim])], [_value("action", ["batch", act_dim])],
                [numpy_helper.from_array(weights.astype(np.float32), "W")])  # fmt: skip


def counter_policy(path: Path, switch_at: float = 2.5) -> Path:
    """A recurrent policy: state ``h`` ``[batch, 2]`` counts steps (``h_out = h_in + 1``);
    ``logits = [switch_at, h_in[:, 0]]``, so it pushes left (0) for the first 3 steps of a
    lifetime (h = 0, 1, 2), then right (1), whatever it observes."""
    nodes = [
        helper.make_node("Add", ["h_in", "one"], ["h_out"]),
        helper.make_node("Slice", ["h_in", "start", "end", "axis"], ["count"]),
        helper.make_node("Mul", ["count", "zero"], ["zeroed"]),
        helper.make_node("Add", ["zeroed", "switch"], ["left"]),
        helper.make_node("Concat", ["left", "count"], ["logits"], axis=1),
    ]
    constants = [
        numpy_helper.from_array(np.ones((1, 2), np.float32), "one"),
        numpy_helper.from_array(np.zeros((1, 1), np.float32), "zero"),
        numpy_helper.from_array(np.full((1, 1), switch_at, np.float32), "switch"),
        numpy_helper.from_array(np.array([0], np.int64), "start"),
        numpy_helper.from_array(np.array([1], np.int64), "end"),
        numpy_helper.from_array(np.array([1], np.int64), "axis"),
    ]
    inputs = [_value("obs", ["batch", 4]), _value("h_in", ["batch", 2])]
    outputs = [_value("logits", ["batch", 2]), _value("h_out", ["batch", 2])]
    return save(path, nodes, inputs, outputs, constants)


def nan_policy(path: Path) -> Path:
    """Logits ``sqrt(-θ)`` (θ the pole angle): NaN exactly when θ > 0."""
    weights = np.zeros((4, 2), np.float32)
    weights[2, :] = -1.0
    nodes = [helper.make_node("MatMul", ["obs", "W"], ["minus"]),
             helper.make_node("Sqrt", ["minus"], ["logits"])]  # fmt: skip
    return save(path, nodes, [_value("obs", ["batch", 4])], [_value("logits", ["batch", 2])],
                [numpy_helper.from_array(weights, "W")])  # fmt: skip


def unknown_op(path: Path) -> Path:
    """A graph with an operator no runtime has (``NoSuchOp``)."""
    return save(path, [helper.make_node("NoSuchOp", ["obs"], ["logits"])],
                [_value("obs", ["batch", 4])], [_value("logits", ["batch", 2])])  # fmt: skip


def constant_logits(path: Path, action: int, n: int = 2) -> Path:
    """Logits ``obs @ 0 + onehot(action)``: always ``action``, by a margin of 1."""
    bias = np.zeros((1, n), np.float32)
    bias[0, action] = 1.0
    nodes = [helper.make_node("MatMul", ["obs", "W"], ["zero"]),
             helper.make_node("Add", ["zero", "B"], ["logits"])]  # fmt: skip
    constants = [numpy_helper.from_array(np.zeros((4, n), np.float32), "W"),
                 numpy_helper.from_array(bias, "B")]  # fmt: skip
    return save(path, nodes, [_value("obs", ["batch", 4])], [_value("logits", ["batch", n])],
                constants)  # fmt: skip
