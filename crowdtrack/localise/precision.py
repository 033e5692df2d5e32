"""The localiser's arithmetic: fp32, or bf16 where the CPU computes it natively.

CPUs with AMX tiles or AVX-512 BF16 run bfloat16 convolutions several times faster than fp32
(oneDNN through PyTorch); elsewhere bf16 is emulated and far slower, and int8 (PyTorch's x86
quantisation backend) measured no faster than fp32 on an AVX2 CPU (the benchmarks page of the
docs), so ``auto`` takes bf16 only where the CPU has it, and fp32 otherwise. The choice is made
once, when the run starts, and reported in its summary.
"""

from __future__ import annotations

import copy

import torch

from crowdtrack.errors import ConfigError
from crowdtrack.localise.infer import Localiser

PRECISIONS = ("auto", "fp32", "bf16")


def native_bf16() -> bool:
    """Whether this CPU computes bf16 natively (AMX tiles or AVX-512 BF16)."""
    cpu = getattr(torch, "cpu", None)
    checks = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")
    return any(bool(getattr(cpu, name, lambda: False)()) for name in checks)


def choose_precision(asked: str) -> tuple[str, str]:
    """The precision to run for ``asked`` (auto, fp32, bf16) and why.

    Raises:
        ConfigError: for a precision that is none of :data:`PRECISIONS`.
    """
    if asked not in PRECISIONS:
        raise ConfigError("--precision", f"must be one of {', '.join(PRECISIONS)}, got {asked!r}")
    if asked != "auto":
        return asked, f"--precision {asked}"
    if native_bf16():
        return "bf16", "the CPU computes bf16 natively (AMX or AVX-512 BF16)"
    return "fp32", f"the CPU has no native bf16 (capability {torch.backends.cpu.get_cpu_capability()})"


def with_precision(localiser: Localiser, precision: str) -> Localiser:
    """``localiser`` computing in ``precision`` (a copy for bf16: the given one is left as it is; the
    outputs are fp32 either way)."""
    if precision == "fp32":
        return localiser
    if precision != "bf16":
        raise ConfigError("precision", f"must be fp32 or bf16, got {precision!r}")
    model = copy.deepcopy(localiser.model).to(torch.bfloat16)
    return Localiser(model, threshold=localiser.threshold, tile=localiser.tile,
                     takes_raw_bgr=localiser.takes_raw_bgr, tile_overlap=localiser.tile_overlap)
