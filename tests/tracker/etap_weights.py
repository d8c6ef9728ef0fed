"""The seeded weights of the ETAP model fixtures (fixtures/etap_model/PROVENANCE.md)."""

import numpy as np
import torch


def seeded_weights(model: torch.nn.Module) -> dict[str, torch.Tensor]:
    """The fixture's weights: parameter k of the sorted state-dict keys is randn from Generator seed k,
    divided by sqrt(fan-in) for matrices, 0.1x for biases, 1 + 0.1x for norm scales; buffers kept."""
    names = {name for name, _ in model.named_parameters()}
    state = model.state_dict()
    for k, key in enumerate(sorted(state)):
        if key not in names:
            continue
        shape = state[key].shape
        noise = torch.randn(shape, generator=torch.Generator().manual_seed(k), dtype=torch.float32)
        if len(shape) >= 2 and "virtual_tracks" not in key:
            noise /= float(np.prod(shape[1:])) ** 0.5
        elif key.endswith("bias"):
            noise *= 0.1
        elif len(shape) == 1:
            noise = 1 + 0.1 * noise
        if key.startswith("updateformer.flow_head"):
            noise *= 0.01  # small updates: outputs depend smoothly on inputs and summation order
        state[key] = noise
    return state


FLOW_HARMONICS = slice(2, 130)  # token channels of the flow embedding's sin/cos (after the raw displacement)
VISIBLE_LOGIT_SHIFT = 2.0  # puts the fixture's visibility logits on both sides of ETAP's 0.8 threshold


def conditioned_weights(model: torch.nn.Module) -> dict[str, torch.Tensor]:
    """The seeded weights made well-conditioned for end-to-end metric checks: the update transformer
    ignores the flow embedding's harmonics (angular rates up to ~970 rad/px, which make a random-weight
    model turn a 1e-7 input difference into 0.4 px), and the visibility bias is raised by 2."""
    state = seeded_weights(model)
    state["updateformer.input_transform.weight"][:, FLOW_HARMONICS] = 0
    state["vis_predictor.0.bias"] += VISIBLE_LOGIT_SHIFT
    return state
