"""Kernel parameters follow one naming convention, and launches take them by name (sim/launch.py)."""

import pytest
import warp as wp
from warp_percussion.kernels import modal
from warp_percussion.kernels.ik import ik_path_kernel
from warp_percussion.kernels.queries import query_kernels
from warp_percussion.kernels.step import step_kernel

from warp_percussion.bodies.character import load_character
from warp_percussion.sim.io import build_model
from warp_percussion.sim.launch import MODEL_FIELDS, kernel_arguments, kernel_parameter_groups, kernel_parameters

TOPOLOGIES = {"adult": load_character("adult").topology}


def _model_kernels():
    """Every kernel launched with the simulation Model's arrays (the parameter lists do not depend on the tree)."""
    for name, topology in TOPOLOGIES.items():
        for mode in ("joint", "hybrid"):
            for coupled in (False, True):
                yield f"step-{name}-{mode}-{coupled}", step_kernel(topology, mode, coupled=coupled)
        fk, fd = query_kernels(topology)
        yield f"fk-{name}", fk
        yield f"fd-{name}", fd
        yield f"ik-{name}", ik_path_kernel(topology, 3)


MODEL_KERNELS = dict(_model_kernels())
MODAL_KERNELS = {k.key: k for k in (modal.evaluate_strike_gains, modal.synthesize_mode_lanes, modal.step_membrane,
                                    modal.evaluate_displacement)}


def _suffix_problems(kernel):
    problems = []
    groups = kernel_parameter_groups(kernel)
    grouped = [name for names in groups.values() for name in names]
    if grouped != kernel_parameters(kernel):
        problems.append(f"parameters outside a '# Group:' comment: {set(kernel_parameters(kernel)) - set(grouped)}")
    arrays = {arg.label for arg in kernel.adj.args if wp.types.is_array(arg.type)}
    for group, names in groups.items():
        g = group.lower()
        suffix = "_io" if "in/out" in g else "_out" if g.endswith("out") else "_in" if g.endswith(" in") or g == "in" \
            else None
        for name in names:
            if suffix and name in arrays and not name.endswith(suffix):
                problems.append(f"{group}: {name} should end in {suffix}")
    return problems


@pytest.mark.parametrize("key", sorted(MODEL_KERNELS))
def test_model_groups_name_model_fields(key):
    """A kernel's ``# Model:`` parameters are Model fields by name, so a launch can take them from the
    Model without a hand-kept list; inputs end in ``_in``, outputs in ``_out``, in/out in ``_io``."""
    kernel = MODEL_KERNELS[key]
    model_groups = {g: names for g, names in kernel_parameter_groups(kernel).items() if g.startswith("Model")}
    assert model_groups, "no '# Model:' group"
    stray = [n for names in model_groups.values() for n in names if n not in MODEL_FIELDS]
    assert not stray, f"not Model fields: {stray}"
    assert not _suffix_problems(kernel)


@pytest.mark.parametrize("key", sorted(MODAL_KERNELS))
def test_membrane_kernels_follow_the_suffix_convention(key):
    """The membrane kernels group their parameters with the same suffixes (scalars exempt)."""
    assert not _suffix_problems(MODAL_KERNELS[key])


def test_kernel_arguments_take_model_fields_by_name_and_refuse_strays():
    """``kernel_arguments`` puts each Model field where the kernel names it, takes the other values
    by name, and refuses a missing parameter or a value no parameter takes."""
    character = load_character("adult")
    model = build_model([character, character])
    fk, _ = query_kernels(character.topology)
    values = {name: object() for name in kernel_parameters(fk) if name not in MODEL_FIELDS}
    args = kernel_arguments(fk, values, model=model)
    for name, arg in zip(kernel_parameters(fk), args):
        assert arg is (values[name] if name in values else getattr(model, name))
    with pytest.raises(KeyError, match="q_in"):
        kernel_arguments(fk, {k: v for k, v in values.items() if k != "q_in"}, model=model)
    with pytest.raises(KeyError, match="q_typo"):
        kernel_arguments(fk, {**values, "q_typo": 0}, model=model)
