"""Dynamic time warping of key-frame sequences and their clustering into mean key-frames.

The sequences are short (one demonstration has some 5 to 30 key-frames), each key-frame a point
``(y, lateral, speed)`` scaled per dimension so that the three are comparable.

Library choice. tslearn and dtaidistance were measured on this workload (15 x 18 key-frames,
three dimensions, one warping path): tslearn's ``dtw_path`` takes 0.2 ms a call but 1.8 s to
import and 6 s of JIT compilation on the first call, which alone breaks the 5 s training budget;
dtaidistance's ``dtw_ndim.warping_path`` takes 1.8 ms a call (its n-dimensional path runs in
Python). The plain dynamic programme below takes 0.3 ms, returns the same paths as
dtaidistance, and needs no dependency, so it is used.

Clustering is DTW barycentre averaging (Petitjean et al. 2011): start from the demonstration of
median key-frame count, align every sequence to the current mean, replace each mean key-frame by
the average of what was matched to it, and repeat.

Many-to-one matches. DTW may map several key-frames of one demonstration onto one mean key-frame
(and one key-frame onto several mean key-frames). Each demonstration contributes exactly one
sample per mean key-frame: the average of its key-frames matched there. Mean and standard
deviation per mean key-frame are then taken over demonstrations, so a demonstration with many
key-frames in one place does not weigh more than one with few. A key-frame matched to several
mean key-frames contributes to each of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from preempt_base import InvalidInputError

__all__ = ["ClusteredKeyframes", "cluster_keyframes", "dtw_path"]


def dtw_path(a: np.ndarray, b: np.ndarray) -> tuple[list[tuple[int, int]], float]:
    """Optimal warping path between two sequences of points and its cost.

    Parameters
    ----------
    a, b
        Sequences of shape (N, D) and (M, D); the local cost is the squared Euclidean
        distance.

    Returns
    -------
    path, cost
        Matched index pairs ``(i, j)`` from ``(0, 0)`` to ``(N-1, M-1)``, monotone in both
        indices, and the summed local cost along it.
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.atleast_2d(np.asarray(b, dtype=float))
    if a.shape[1] != b.shape[1]:
        raise InvalidInputError(f"sequences differ in dimension: {a.shape[1]} and {b.shape[1]}")
    local = ((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2)
    n, m = local.shape
    total = np.full((n + 1, m + 1), np.inf)
    total[0, 0] = 0.0
    for i in range(1, n + 1):
        row, previous, cost = total[i], total[i - 1], local[i - 1]
        for j in range(1, m + 1):
            row[j] = cost[j - 1] + min(previous[j - 1], previous[j], row[j - 1])
    path = []
    i, j = n, m
    while i > 0 and j > 0:
        path.append((i - 1, j - 1))
        diagonal, up, left = total[i - 1, j - 1], total[i - 1, j], total[i, j - 1]
        if diagonal <= up and diagonal <= left:
            i, j = i - 1, j - 1
        elif up <= left:
            i -= 1
        else:
            j -= 1
    path.reverse()
    return path, float(total[n, m])


@dataclass(frozen=True)
class ClusteredKeyframes:
    """Mean key-frames of a set of sequences, in the sequences' own (unscaled) units."""

    mean: np.ndarray
    """Mean of every clustered key-frame, shape (K, D)."""
    std: np.ndarray
    """Standard deviation over demonstrations of every clustered key-frame, shape (K, D)."""
    n_sequences: int
    """Number of demonstrations clustered."""
    iterations: int
    """Barycentre iterations run."""


def _matched_per_sequence(mean: np.ndarray, sequence: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """One sample per mean key-frame: the average of the sequence's key-frames matched there."""
    path, _ = dtw_path(mean / scale, sequence / scale)
    sums = np.zeros_like(mean)
    counts = np.zeros(mean.shape[0])
    for i, j in path:
        sums[i] += sequence[j]
        counts[i] += 1
    return sums / counts[:, None]


def cluster_keyframes(
    sequences: list[np.ndarray], scale: np.ndarray, iterations: int = 5, tolerance: float = 1e-6
) -> ClusteredKeyframes:
    """DTW barycentre averaging of key-frame sequences (see the module docstring).

    Parameters
    ----------
    sequences
        One array of shape (N_i, D) per demonstration.
    scale
        Per-dimension scale (D,) dividing the values before distances are taken.
    iterations
        Largest number of barycentre updates.
    tolerance
        Stop when the mean moves less than this (in scaled units).
    """
    if not sequences:
        raise InvalidInputError("cluster_keyframes needs at least one key-frame sequence")
    sequences = [np.atleast_2d(np.asarray(seq, dtype=float)) for seq in sequences]
    scale = np.asarray(scale, dtype=float).reshape(-1)
    if any(seq.shape[1] != scale.size for seq in sequences) or (scale <= 0).any():
        raise InvalidInputError(f"every sequence needs {scale.size} columns and scale must be positive")
    lengths = np.array([seq.shape[0] for seq in sequences])
    start = int(np.argsort(lengths, kind="stable")[(lengths.size - 1) // 2])
    mean = sequences[start].copy()
    matched = np.empty((len(sequences), *mean.shape))
    done = 0
    for done in range(1, iterations + 1):  # noqa: B007 - the count is reported
        for index, sequence in enumerate(sequences):
            matched[index] = _matched_per_sequence(mean, sequence, scale)
        updated = matched.mean(axis=0)
        shift = float(np.max(np.abs(updated - mean) / scale))
        mean = updated
        if shift < tolerance:
            break
    ddof = 1 if len(sequences) > 1 else 0
    return ClusteredKeyframes(mean=mean, std=matched.std(axis=0, ddof=ddof),
                              n_sequences=len(sequences), iterations=done)
