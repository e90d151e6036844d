"""Episode logs: what a tree did, tick by tick, in a documented, versioned, append-only format.

Written by :mod:`tendtree.episodes.writer`, read by :mod:`tendtree.episodes.reader`.

Format ``tendtree.episode_log`` version 1.0 (also in ``docs/episode-log.md``)
-------------------------------------------------------------------------------

An episode is a folder holding ``episode.jsonl`` and ``streams-NNNN.npz`` chunk files. A log
folder (the ``--log DIR`` of a command) holds one episode folder per episode, named
``NNNN-<label>``.

``episode.jsonl`` is JSON lines, one record per line, each a JSON object with a ``"type"``. The
file is only appended to, and flushed after every line, so a run that crashes leaves every
record written before the crash. Times ``t`` are on the robot clock [s]; ``i`` is the tick
index (0 for the first tick). Records:

``header`` (first line)
    ``format`` ("tendtree.episode_log"), ``version`` ("MAJOR.MINOR"), ``run`` (what is needed to
    re-run the episode: ``command`` "teach"/"tend", ``cell`` (CellConfig dict), ``seed``,
    ``namespace``, ``options`` (the tree's options), ``skill_dir`` for tend), ``argv``,
    ``tendtree_version``, ``code_digest`` (hash of the sources,
    :func:`tendtree.episodes.writer.code_digest`),
    ``created`` (wall-clock ISO time, metadata only), ``streams`` (name → rate [Hz], unit,
    columns; may come in a ``streams`` record), ``tree`` (the nodes, see below; may be null and
    come in a ``tree`` record).
``tree``
    ``nodes``: one dict per node in pre-order (``id`` 0 is the root): ``id``, ``parent``,
    ``name``, ``type``, ``kind``, ``memory``, ``policy``, ``slot``
    (:func:`tendtree.trees.structure.tree_structure`). Status records refer to nodes by ``id``.
``status``
    ``i``, ``t``, ``changed``: {node id (string): status} for every node whose status differs
    from the previous tick ("RUNNING", "SUCCESS", "FAILURE", "INVALID"); only ticks where
    something changed are written. A node starts as "INVALID".
``failure``
    ``i``, ``t``, ``node``, ``name``, ``message``: a leaf changed to FAILURE, with its feedback.
``bb``
    ``i``, ``t``, ``key`` (absolute), ``client`` (the writer's name), ``op`` ("INITIALISED",
    "WRITE", "UNSET"), ``value``: a summary (:func:`tendtree.episodes.values.summarise`:
    numbers and strings as they are, arrays of at most 16 elements in full, larger ones as
    ``{"array": shape, "dtype", "min", "max"}``, dataclasses by their fields). A write whose
    writer and summary equal the previous one of that key is counted, not written
    (``end.bb_repeats``).
``step``
    ``i``, ``t``, ``record``: one decision of a learned leaf (the new entries of the
    blackboard's ``step_log`` list: state, action, α, ...), summarised.
``chunk``
    ``file``, ``t0``, ``t1``, ``counts`` (samples per stream): a chunk file was completed.
``end`` (last line of a complete episode)
    ``status``, ``ticks``, ``duration_s``, ``reason`` (the failure reason, "" on success),
    ``metrics`` (optional dict), ``bb_repeats``, ``wall_s`` (metadata only). Missing when the run
    crashed or was killed.

``streams-NNNN.npz`` (NumPy ``savez``, no pickled objects) holds, for every stream with samples
in that chunk, ``<name>.t`` (n,) [s] and ``<name>.v`` (n, k). A chunk is written to a temporary
name and renamed, so a chunk file is always complete; chunks are written every ``chunk_s`` of
robot time and at the end, so a crash loses at most the last ``chunk_s`` of stream samples.
Streams (sampled on the robot clock at their own rates):

============== ============================================ ======================
name           columns                                      unit
============== ============================================ ======================
wrench         fx fy fz tx ty tz (TCP frame, filtered)      N, N·m
tcp            x y z rx ry rz (base_T_tcp, rotation vector) m, rad
q              q1..q6                                       rad
holder_wrench  fx fy fz tx ty tz (simulation ground truth)  N, N·m
contact_force  robot links/tool contact |F| (sim truth)     N
ibvs_error_px  RMS feature error, at each write of the key  px
============== ============================================ ======================

Readers accept every file of the same major version (unknown record types and fields are
ignored: minor versions only add), refuse other major versions with an
:class:`~tendtree.skills.errors.ArtefactError`, and ignore a truncated last line.
"""

from __future__ import annotations

from typing import Any

from tendtree.skills.errors import ArtefactError

FORMAT_NAME = "tendtree.episode_log"
#: "MAJOR.MINOR": a reader accepts its own major version; minor versions only add fields/records.
FORMAT_VERSION = "1.0"
EVENTS_FILE = "episode.jsonl"
CHUNK_GLOB = "streams-*.npz"


def check_version(header: dict[str, Any], where: str) -> None:
    """Accept headers of this format and major version.

    Raises:
        ArtefactError: another format or another major version, with what to do.
    """
    if header.get("format") != FORMAT_NAME:
        raise ArtefactError(
            f"{where}: not a tendtree episode log (format {header.get('format')!r},"
            f" expected {FORMAT_NAME!r})"
        )
    version = str(header.get("version", ""))
    major = version.split(".")[0]
    ours = FORMAT_VERSION.split(".")[0]
    if not major.isdigit() or major != ours:
        raise ArtefactError(
            f"{where}: episode-log format version {version!r} is not supported; "
            f"this tendtree reads version {ours}.x (use the tendtree release that "
            "wrote the log)"
        )
