"""Skills as files: a versioned ``.npz`` format with no pickle (see ``docs/skills.md``).

A skill file is a NumPy ``.npz`` archive of named numeric arrays plus one entry,
``header``, a JSON text with ``format`` = ``"vistiff-skill"``, ``version`` (1),
``kind``, ``params`` (what rebuilds the skill), ``metadata`` (channels, units,
stiffness range, orientation, Ω, provenance given by the caller), ``entries`` (every
array's shape and dtype), ``vistiff_version``, ``numpy_version`` and ``created``.

Kinds:

=================== ============================================ =======================
kind                saved from                                   loaded as
=================== ============================================ =======================
``periodic-skill``  :class:`~vistiff.skills.PeriodicSkillPlayer`  the same, DMP at start
``periodic-dmp``    :class:`~vistiff.skills.PeriodicDMP`          the same, at its start
``discrete-dmp``    :class:`~vistiff.skills.DiscreteDMP`          the same, reset
``dual-stage-gmr``  :class:`~vistiff.skills.DualStageSkill`       the same, reset
``hrl-policy``      :class:`~vistiff.rl.sac.HybridSAC` (actor)    ``HybridSAC`` (needs torch)
=================== ============================================ =======================

A loaded skill reproduces the saved one's outputs bit for bit (rollouts, Commands,
predictions, deterministic actions). ``skills/`` knows nothing of learners: the
``hrl-policy`` kind is added by :mod:`vistiff.rl.policy_file` through
:func:`register_kind` when :mod:`vistiff.rl` is imported (``import vistiff`` does), and
only it imports torch, when a policy is saved or loaded.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from vistiff.errors import InvalidArgumentError, SkillFileError
from vistiff.skills.files import _container, _kinds
from vistiff.skills.files._container import SKILL_FORMAT, SKILL_VERSION, SkillData, read_header

#: Kinds added by higher layers: kind -> (accepts(skill) -> bool, encode, decode).
_ADDED: dict[str, tuple[Callable[[Any], bool], Callable[[Any], SkillData],
                        Callable[[SkillData], Any]]] = {}


def register_kind(kind: str, accepts: Callable[[Any], bool],
                  encode: Callable[[Any], SkillData],
                  decode: Callable[[SkillData], Any]) -> None:
    """Add a kind of skill file (how :mod:`vistiff.rl` adds ``hrl-policy``).

    Parameters
    ----------
    kind : str
        The header's ``kind``; not one of the built-in kinds.
    accepts : callable
        ``accepts(skill)``: whether :func:`save_skill` should write ``skill`` as this kind.
    encode, decode : callable
        ``encode(skill) -> SkillData`` and ``decode(SkillData) -> skill``.
    """
    if kind in _kinds.DECODERS:
        raise InvalidArgumentError(f"kind {kind!r} is built in; choose another name")
    _ADDED[kind] = (accepts, encode, decode)


def kinds() -> tuple[str, ...]:
    """Every kind this vistiff reads and writes now."""
    return (*_kinds.DECODERS, *_ADDED)


def _encode(skill: Any) -> SkillData:
    for cls, encode in _kinds.ENCODERS:
        if isinstance(skill, cls):
            return encode(skill)
    for accepts, encode, _ in _ADDED.values():
        if accepts(skill):
            return encode(skill)
    raise InvalidArgumentError(
        f"cannot save a {type(skill).__name__} as a skill file; kinds: {list(kinds())}")


def _check_channels(data: SkillData) -> None:
    """Channel metadata (``channels``, ``units``, ``stiffness_channels``) fits ``n_dims``."""
    n, meta = data.params.get("n_dims"), data.metadata
    if n is None:
        return
    for key in ("channels", "units"):
        if key in meta and (not isinstance(meta[key], list | tuple) or len(meta[key]) != n):
            raise InvalidArgumentError(f"metadata {key!r} must list the skill's {n} channels, "
                                       f"got {meta[key]!r}")
    idx = meta.get("stiffness_channels", [])
    if not isinstance(idx, list | tuple) or not all(
            isinstance(i, int) and not isinstance(i, bool) and 0 <= i < n for i in idx):
        raise InvalidArgumentError(f"metadata 'stiffness_channels' must be channel indices in "
                                   f"[0, {n}), got {idx!r}")


def save_skill(path: Path | str, skill: Any, **metadata: Any) -> Path:
    """Write ``skill`` to the skill file ``path`` (an ``.npz``, replaced atomically).

    Parameters
    ----------
    path : path
        The file to write (conventionally ``skill.npz``).
    skill : PeriodicSkillPlayer, PeriodicDMP, DiscreteDMP, DualStageSkill or HybridSAC
        A learned skill. A player that overrides the learned stiffness with a callable,
        a DMP that has learned nothing and an unfitted dual-stage skill are refused.
    **metadata
        Plain JSON stored in the header's ``metadata`` next to what is derived from the
        skill (e.g. ``task="groove"``, ``channels=[...]``, ``units=[...]``,
        ``stiffness_channels=[...]``, ``stiffness_range=[lo, hi]``). ``channels`` and
        ``units`` must list one entry per DMP channel.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InvalidArgumentError
        An unsupported or unlearned skill, metadata that is not plain JSON, or that
        contradicts what the skill itself says.
    """
    data = _encode(skill)
    for key, value in _container.plain_json("metadata", metadata).items():
        if key in data.metadata and data.metadata[key] != value:
            raise InvalidArgumentError(f"metadata {key!r} = {value!r} contradicts the skill's "
                                       f"own {data.metadata[key]!r}")
        data.metadata[key] = value
    _check_channels(data)
    return _container.write(path, data)


def load_skill(path: Path | str) -> Any:
    """Read the skill file ``path`` and rebuild its skill (see the module's table of kinds).

    Everything is read and checked before a skill is built; on any problem nothing is
    returned.

    Raises
    ------
    SkillFileError
        Missing, not an ``.npz``, corrupted, holding a pickled object array, foreign (no
        vistiff header), an unknown version or kind, missing or malformed entries or
        parameters.
    ImportError
        An ``hrl-policy`` file without PyTorch installed (``pip install 'vistiff[rl]'``).
    """
    _, data = _container.read(path)
    if data.kind in _kinds.DECODERS:
        decode = _kinds.DECODERS[data.kind]
    elif data.kind in _ADDED:
        decode = _ADDED[data.kind][2]
    else:
        raise data.fail(f"unknown skill kind {data.kind!r}; this vistiff reads {list(kinds())}")
    try:
        return decode(data)
    except SkillFileError:
        raise
    except (ValueError, RuntimeError) as exc:  # the skills' own checks, torch's shape checks
        raise data.fail(f"invalid {data.kind} skill: {exc}") from None


__all__ = ["SKILL_FORMAT", "SKILL_VERSION", "SkillData", "kinds", "load_skill",
           "read_header", "register_kind", "save_skill"]
