"""aced_cli.train, resume and load_policy: the signatures of their implementations, so that help() shows the
parameters, a docstring naming each, and no training module loaded by ``import aced_cli``."""

import inspect
import subprocess
import sys

import pytest

import aced_cli
from aced_cli.training import checkpoint, resume, trainer

PUBLIC = [
    (aced_cli.train, trainer.train),
    (aced_cli.resume, resume.resume),
    (aced_cli.load_policy, checkpoint.load_policy),
]


@pytest.mark.parametrize("public, implementation", PUBLIC, ids=[p.__name__ for p, _ in PUBLIC])
def test_each_public_function_has_its_implementations_signature_and_names_its_parameters(public, implementation):
    signature = inspect.signature(public)
    assert signature == inspect.signature(implementation)
    assert list(signature.parameters)  # help() shows them, not *args, **kwargs
    doc = inspect.getdoc(public)
    for name, parameter in signature.parameters.items():
        shown = f"**{name}" if parameter.kind is inspect.Parameter.VAR_KEYWORD else name
        assert f"{shown}:" in doc, f"{public.__name__}'s docstring does not name {shown}"
    assert "Returns" in doc


def test_importing_the_package_does_not_load_the_training_modules():
    heavy = ("aced_cli.training.trainer", "gymnasium")
    code = f"import sys, aced_cli; print(sorted(m for m in {heavy} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
