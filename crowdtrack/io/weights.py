"""Network weights on disk: the localiser's and the crop classifier's, ours and the authors', read safely.

A PyTorch file is a pickle, and a pickle can name any function to call while it loads: a crafted
``.pt`` runs whatever code it likes under a plain ``torch.load``. So nothing here unpickles
arbitrary objects. Our own files (``crowdtrack train localiser``'s ``best.pt``/``last.pt``, the
classifier's ``cls.pt``, the authors' classifier state dicts) hold only tensors and plain values,
and load with ``torch.load(weights_only=True)``, PyTorch's restricted unpickler. The authors' DOT
checkpoints are Lightning dicts whose hyper-parameters also pickle omegaconf and Lightning
objects (and a dict subclass, which the restricted unpickler cannot fill), so
:func:`read_authors_checkpoint` unpickles them with an unpickler of its own that resolves an
explicit list of globals, those that rebuild tensors (:data:`TENSOR_GLOBALS`), and lets every
other global in only as an inert stand-in (:class:`InertPlaceholder`), a class with no behaviour
that keeps its arguments: a function a malicious file names (``eval``, ``os.system``,
``numpy.testing``'s ``runstring``) becomes such a stand-in too, so it never runs. The network's
tensors are all that is used.
"""

from __future__ import annotations

import _compat_pickle
import functools
import io
import pickle
import types
import warnings
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

from crowdtrack.errors import InputError

#: The shipped DOT-lite weights (trained on ``crowdtrack sim`` frames: ``training/``).
SHIPPED_LOCALISER = Path(__file__).parents[1] / "localise" / "weights" / "dot-lite.pt"
#: The shipped crop-classifier weights (``training/make_classifier.sh``).
SHIPPED_CLASSIFIER = Path(__file__).parents[1] / "track" / "weights" / "cls-sim.pt"
#: A thinner DOT-lite (half the widths, about 2.3 times faster; ``training/train_fast.sh``), for real
#: time where some accuracy may go: ``--weights fast``.
FAST_LOCALISER = Path(__file__).parents[1] / "localise" / "weights" / "dot-lite-fast.pt"
#: Localiser weights a user names rather than gives as a file.
NAMED_LOCALISERS = {"shipped": SHIPPED_LOCALISER, "fast": FAST_LOCALISER}


def named_localiser(path: str | Path | None) -> Path | None:
    """The shipped file a name of :data:`NAMED_LOCALISERS` stands for (anything else as given).

    >>> named_localiser("fast").name, named_localiser(None)
    ('dot-lite-fast.pt', None)
    """
    if path is not None and str(path) in NAMED_LOCALISERS and not Path(path).exists():
        return NAMED_LOCALISERS[str(path)]
    return Path(path) if path is not None else None

#: What a file that is not a torch file, or is damaged, raises in ``torch.load``.
_UNREADABLE = (pickle.UnpicklingError, zipfile.BadZipFile, EOFError, RuntimeError, ValueError, KeyError,
               IndexError, TypeError, AttributeError, OverflowError, UnicodeDecodeError, MemoryError)


def read_weights(path: str | Path, what: str = "weights") -> Any:
    """What a file of tensors and plain values holds, through PyTorch's restricted unpickler.

    Raises:
        InputError: the file is missing, not a PyTorch file, or names anything beyond tensors and
            plain values (which is how a file that would run code is refused).
    """
    path = _existing(path, what)
    try:
        return _torch_load(path, weights_only=True)
    except _UNREADABLE as err:
        raise InputError(path, f"not readable as {what}: {_reason(err)}") from None


def read_authors_checkpoint(path: str | Path) -> dict[str, Any]:
    """The top-level dict of one of the authors' Lightning ``.ckpt`` files, every global in it
    outside :data:`TENSOR_GLOBALS` made an inert stand-in (see the module docstring).

    Raises:
        InputError: the file is missing, is not a torch checkpoint, or does not hold a dict.
    """
    path = _existing(path, "checkpoint")
    try:
        content = _torch_load(path, weights_only=False, pickle_module=_STAND_IN_PICKLE)
    except _UNREADABLE as err:
        raise InputError(path, f"cannot read this checkpoint: {_reason(err)}") from None
    if not isinstance(content, dict):
        raise InputError(path, f"expected a checkpoint dict, found {type(content).__name__}")
    return content


#: The only globals a checkpoint may name for real: what rebuilds tensors, parameters and their
#: storages, and ordered dicts. Each builds data and calls nothing the file chooses.
TENSOR_GLOBALS = frozenset({
    ("collections", "OrderedDict"), ("torch._utils", "_rebuild_tensor_v2"), ("torch._utils", "_rebuild_tensor"),
    ("torch._utils", "_rebuild_parameter"), ("torch._utils", "_rebuild_parameter_with_state"), ("torch", "Size"),
    *(("torch", f"{kind}Storage") for kind in ("Float", "Double", "Half", "BFloat16", "Long", "Int", "Short",
                                               "Char", "Byte", "Bool")),
    ("torch.storage", "UntypedStorage"), ("torch", "UntypedStorage"),
})


class _StandInUnpickler(pickle.Unpickler):
    """Resolves :data:`TENSOR_GLOBALS` and makes every other global an inert stand-in."""

    def find_class(self, module: str, name: str) -> Any:
        # torch.save writes protocol 2, which names builtins the Python 2 way (``__builtin__``): read
        # the Python 3 names, as pickle itself does
        module, name = _compat_pickle.NAME_MAPPING.get((module, name), (module, name))
        module = _compat_pickle.IMPORT_MAPPING.get(module, module)
        if (module, name) in TENSOR_GLOBALS:
            return super().find_class(module, name)
        return placeholder_class(module, name)


_STAND_IN_PICKLE = types.ModuleType("crowdtrack_stand_in_pickle", "pickle, with every non-tensor global inert")
_STAND_IN_PICKLE.Unpickler = _StandInUnpickler  # type: ignore[attr-defined]
_STAND_IN_PICKLE.load = lambda file, **kw: _StandInUnpickler(file, **kw).load()  # type: ignore[attr-defined]
_STAND_IN_PICKLE.loads = lambda data, **kw: _StandInUnpickler(io.BytesIO(data), **kw).load()  # type: ignore[attr-defined]
_STAND_IN_PICKLE.UnpicklingError = pickle.UnpicklingError  # type: ignore[attr-defined]


def load_authors_dot(path: str | Path, down_scale_without_pd: int = 2) -> Any:
    """The paper's :class:`~crowdtrack.localise.dot.DotModel` from one of the authors' Lightning ``.ckpt``
    files (eval mode, CPU), read safely.

    Args:
        down_scale_without_pd: input over mask size for plain-DOT checkpoints, whose weights cannot
            tell (2 DroneCrowd, 4 UP-COUNT); PD checkpoints ignore it.

    Raises:
        InputError: a missing or unreadable file, no ``state_dict``, or weights of another architecture.
    """
    return _authors_model(read_authors_checkpoint(path), path, down_scale_without_pd)


def _authors_model(checkpoint: dict[str, Any], path: str | Path, down_scale_without_pd: int = 2) -> Any:
    """The authors' DOT of a checkpoint read, refused when its loaded weights are not all finite."""
    from crowdtrack.localise.checkpoint import authors_model

    model = authors_model(checkpoint, str(path), down_scale_without_pd)
    check_finite(path, model.state_dict())
    return model


def read_dot_lite(path: str | Path, what: str = "localiser weights") -> dict[str, Any]:
    """One of our DOT-lite checkpoints (``best.pt``, ``last.pt``), checked as :func:`check_dot_lite` does.

    Raises:
        InputError: an unreadable file, or not a DOT-lite checkpoint whose weights fit its layout.
    """
    state = read_weights(path, what)
    check_dot_lite(state, path)
    return state


def check_dot_lite(state: Any, path: str | Path) -> None:
    """Refuse a DOT-lite checkpoint whose ``model_config`` is no layout, whose ``model`` tensors do not
    fit that layout (keys and shapes), or whose weights are not all finite.

    Every command that loads DOT-lite weights (track, localise, annotate, batch, ``train --init``) comes
    through here, so a damaged file is refused in one line before any work, never in torch's
    many-line ``load_state_dict`` error halfway through, nor run as NaN weights that find no one.

    Raises:
        InputError: naming ``path`` and the first tensor at fault.
    """
    from crowdtrack.localise.dot_lite import DotLite, dot_lite_config

    config = dot_lite_config(state, str(path))
    tensors = state["model"]
    if not isinstance(tensors, Mapping):
        raise InputError(path, f"its 'model' is not a state dict of tensors but a {type(tensors).__name__}")
    with torch.device("meta"):  # the layout's shapes without allocating its weights
        expected = DotLite(config).state_dict()
    check_layout(path, expected, tensors)
    check_finite(path, tensors)


def check_layout(path: str | Path, expected: Mapping[str, torch.Tensor], tensors: Mapping[str, Any]) -> None:
    """Refuse ``tensors`` whose keys or shapes differ from the ``expected`` state dict's, naming the
    first difference in the model's own order (and how many there are).

    >>> check_layout("a.pt", {"w": torch.zeros(2, 3)}, {"w": torch.zeros(1)})
    Traceback (most recent call last):
    ...
    crowdtrack.errors.InputError: a.pt: the weights do not fit their model_config: w has shape [1], the layout ...
    """
    missing = [key for key in expected if key not in tensors]
    unexpected = [key for key in tensors if key not in expected]
    wrong = [key for key in expected if key in tensors and (not isinstance(tensors[key], torch.Tensor)
                                                             or tensors[key].shape != expected[key].shape)]
    problems = []
    if missing:
        problems.append(f"{len(missing)} missing tensors ({', '.join(map(str, missing[:3]))}"
                        f"{', …' if len(missing) > 3 else ''})")
    if unexpected:
        problems.append(f"{len(unexpected)} unexpected tensors ({', '.join(map(str, unexpected[:3]))}"
                        f"{', …' if len(unexpected) > 3 else ''})")
    if wrong:
        key, value = wrong[0], tensors[wrong[0]]
        found = f"has shape {list(value.shape)}" if isinstance(value, torch.Tensor) else \
            f"is a {type(value).__name__}, not a tensor"
        more = f" ({len(wrong) - 1} more tensors of another shape)" if len(wrong) > 1 else ""
        problems.append(f"{key} {found}, the layout wants {list(expected[key].shape)}{more}")
    if problems:
        raise InputError(path, "the weights do not fit their model_config: " + "; ".join(problems))


def check_finite(path: str | Path, tensors: Mapping[str, Any]) -> None:
    """Refuse weights holding a NaN or an infinity, naming the first tensor that does: such a network
    runs without error and finds no one (a training that diverged writes them).

    >>> check_finite("a.pt", {"ok": torch.zeros(2), "bad": torch.tensor([1.0, float("nan")])})
    Traceback (most recent call last):
    ...
    crowdtrack.errors.InputError: a.pt: bad holds non-finite values (NaN or infinity); these weights cannot find anyone
    """
    for key, value in tensors.items():
        if isinstance(value, torch.Tensor) and value.is_floating_point() and not bool(torch.isfinite(value).all()):
            raise InputError(path, f"{key} holds non-finite values (NaN or infinity); these weights cannot find "
                                   "anyone")


def load_localiser(path: str | Path | None = None, **options: Any) -> Any:
    """A ready :class:`~crowdtrack.localise.infer.Localiser` from one of our DOT-lite checkpoints, an
    authors' DOT checkpoint, or (None, ``"shipped"``) the shipped DOT-lite weights (``"fast"``: the
    thinner shipped ones); ``options`` go to the Localiser (``threshold``, ``tile``).

    Raises:
        InputError: a missing or unreadable file, or weights of another architecture.
    """
    from crowdtrack.localise.infer import Localiser

    path = named_localiser(path) or SHIPPED_LOCALISER
    _existing(path, "localiser weights")
    try:
        state = _torch_load(path, weights_only=True)
    except _UNREADABLE:
        state = None  # not ours: the authors' Lightning files need their stand-ins
    if isinstance(state, dict) and state.get("architecture") == "dot-lite":
        check_dot_lite(state, path)
        return Localiser.from_state(state, str(path), **options)
    if isinstance(state, dict) and "state_dict" not in state:
        raise InputError(path, "neither a DOT-lite checkpoint (crowdtrack train localiser) nor an authors' DOT "
                               "checkpoint (no 'state_dict')")
    checkpoint = state if isinstance(state, dict) else read_authors_checkpoint(path)
    return Localiser(_authors_model(checkpoint, path), **options)


def load_classifier(path: str | Path | None = None) -> Any:
    """The crop classifier in ``path`` (None: the shipped one): the authors' bare state dict (BGR) or
    a crowdtrack checkpoint.

    Raises:
        InputError: when the file is missing, not a PyTorch file, or holds other weights.
    """
    from crowdtrack.track.classify import classifier_from_state

    path = Path(path) if path is not None else SHIPPED_CLASSIFIER
    classifier = classifier_from_state(read_weights(path, "classifier weights"), str(path))
    check_finite(path, classifier.net.state_dict())
    return classifier


def save_classifier(classifier: Any, path: str | Path) -> None:
    """Write a crop classifier as a crowdtrack checkpoint (:func:`load_classifier` reads it back)."""
    from crowdtrack.track.classify import classifier_state

    save_weights(classifier_state(classifier), path)


def save_weights(state: Mapping[str, Any], path: str | Path) -> None:
    """Write tensors and plain values to ``path`` whole or not at all (a temporary file, then a rename),
    so an interrupted run never leaves half a checkpoint."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        torch.save(dict(state), tmp)
        tmp.replace(path)
    except OSError as err:
        raise InputError(path, f"could not be written: {err.strerror or type(err).__name__}") from None
    except RuntimeError as err:  # torch.save's own wrapper of a refused write (a full disk, no permission)
        raise InputError(path, f"could not be written: {' '.join(str(err).split())[:200]}") from None
    finally:
        tmp.unlink(missing_ok=True)


class InertPlaceholder:
    """Stands in for a global a checkpoint names but we do not let run (omegaconf, Lightning, …).

    It accepts any constructor arguments, pickle state, list items and dict items, and keeps them
    for inspection; it runs no code of the original. Pickle may skip ``__init__``, so every record
    has a class-level default and is created on first write.

    >>> stand_in = InertPlaceholder(1, two=2)
    >>> stand_in.__setstate__({"_content": [3]})
    >>> stand_in.append(4)
    >>> stand_in.args, stand_in.kwargs, stand_in.state, stand_in.items
    ((1,), {'two': 2}, {'_content': [3]}, [4])
    """

    qualified_name = "?"
    args: tuple[Any, ...] = ()
    kwargs: Mapping[str, Any] = types.MappingProxyType({})
    state: Any = None
    items: Sequence[Any] = ()
    mapping: Mapping[Any, Any] = types.MappingProxyType({})

    def __new__(cls, *args: Any, **kwargs: Any) -> InertPlaceholder:
        return super().__new__(cls)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args = args
        self.kwargs = kwargs

    def __setstate__(self, state: Any) -> None:
        self.state = state

    def __call__(self, *args: Any, **kwargs: Any) -> InertPlaceholder:
        """A stand-in called (a method a pickle looked up on another stand-in) gives one more."""
        return type(self)(*args, **kwargs)

    def append(self, item: Any) -> None:
        self.extend([item])

    def extend(self, items: Any) -> None:
        self.items = [*self.items, *items]

    def __setitem__(self, key: Any, value: Any) -> None:
        self.mapping = {**self.mapping, key: value}

    def __repr__(self) -> str:
        return f"<placeholder for {self.qualified_name}>"


@functools.cache
def placeholder_class(module: str, name: str) -> type[InertPlaceholder]:
    """One inert class per foreign global, named like it so that reprs and errors stay readable.

    >>> placeholder_class("omegaconf.listconfig", "ListConfig")()
    <placeholder for omegaconf.listconfig.ListConfig>
    """
    return type(name, (InertPlaceholder,), {"__module__": module, "__qualname__": name,
                                            "qualified_name": f"{module}.{name}"})


def _torch_load(path: Path, **options: Any) -> Any:
    """``torch.load`` on the CPU with its warnings kept off the terminal: a file that is no torch file
    (a bare pickle) makes it warn about the pickle protocol before it fails, and the one line the
    caller raises says all there is to say. The warnings filter changes nothing of what may load."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return torch.load(path, map_location="cpu", **options)


def _existing(path: str | Path, what: str) -> Path:
    path = Path(path)
    if not path.is_file():
        raise InputError(path, f"no such {what} file" if not path.exists() else f"is a folder, not a {what} file")
    return path


def _reason(err: BaseException) -> str:
    """What went wrong, in a few words: torch's own messages run to many lines."""
    text = str(err)
    if isinstance(err, pickle.UnpicklingError) and ("Unsupported global" in text or "unsupported GLOBAL" in text):
        return "it holds objects other than tensors and plain values, refused since loading them could run code"
    if isinstance(err, zipfile.BadZipFile | KeyError | EOFError | pickle.UnpicklingError):
        return "not a PyTorch file, or a damaged one"
    first = text.strip().splitlines()[0][:160] if text.strip() else ""
    return f"{type(err).__name__}: {first}" if first else type(err).__name__
