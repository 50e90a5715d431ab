"""A bag-of-words vocabulary of ORB descriptors, in DBoW2's text format (ORB-SLAM's ``ORBvoc.txt``).

Built by hierarchical k-majority clustering (k-means for binary descriptors under the Hamming
distance: centres are bitwise majorities), ``k`` branches and ``L`` levels, with TF-IDF weights and the
L1 score, as DBoW2 does. File format: a first line ``k L scoring weighting`` (0 0 = L1 norm, TF-IDF),
then one line per node in id order (parents before children; the root, id 0, is implicit):
``parent is_leaf b0 ... b31 weight``. No trailing blank line. ORB-SLAM3 loads it as is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from toolkit.errors import DataError
from toolkit.io import atomic_write_text
from toolkit.slam.kernels import vocabulary_words_kernel
from toolkit.slam.matching import hamming_matrix

DEFAULT_VOCABULARY = Path(__file__).resolve().parent.parent / "assets" / "vocab" / "orbvoc_k10_l3.txt"


class Vocabulary:
    def __init__(
        self, k: int, levels: int, parent: np.ndarray, is_leaf: np.ndarray, desc: np.ndarray, weight: np.ndarray
    ):
        self.k, self.levels = k, levels
        self.parent, self.is_leaf, self.desc, self.weight = parent, is_leaf, desc, weight
        self.children: list[list[int]] = [[] for _ in range(len(parent))]
        for node in range(1, len(parent)):
            self.children[parent[node]].append(node)
        self.children_arr = [np.array(c, int) for c in self.children]
        # the same as flat arrays for the compiled descent (kernels.vocabulary_words_kernel)
        self._child_start = np.cumsum([0] + [len(c) for c in self.children]).astype(np.int64)
        self._child_ids = np.array([c for cs in self.children for c in cs], np.int64)

    @property
    def n_words(self) -> int:
        return int(self.is_leaf.sum())

    # ---- building -------------------------------------------------------------------------------------
    @classmethod
    def build(
        cls, documents: list[np.ndarray], k: int = 10, levels: int = 4, seed: int = 0, iterations: int = 10
    ) -> Vocabulary:
        """Cluster the descriptors of ``documents`` (one (n, 32) uint8 array per image)."""
        rng = np.random.default_rng(seed)
        data = np.concatenate([d for d in documents if len(d)])
        if len(data) < k:
            raise DataError(f"need at least {k} descriptors to build a vocabulary, got {len(data)}")
        parent, is_leaf, desc = [0], [False], [np.zeros(32, np.uint8)]
        queue = [(0, np.arange(len(data)), 0)]  # breadth-first so that ids are in level order
        while queue:
            node, idx, level = queue.pop(0)
            if level == levels or len(idx) <= 1:
                is_leaf[node] = True
                continue
            centres, labels = _kmajority(data[idx], k, rng, iterations)
            for c in range(len(centres)):
                child = len(parent)
                parent.append(node)
                is_leaf.append(False)
                desc.append(centres[c])
                queue.append((child, idx[labels == c], level + 1))
        voc = cls(k, levels, np.array(parent), np.array(is_leaf), np.array(desc, np.uint8), np.zeros(len(parent)))
        voc._set_idf(documents)
        return voc

    def _set_idf(self, documents: list[np.ndarray]) -> None:
        n_docs = len(documents)
        counts = np.zeros(len(self.parent))
        for d in documents:
            if len(d):
                counts[np.unique(self.words(d))] += 1
        leaves = self.is_leaf.copy()
        leaves[0] = False
        self.weight = np.where(leaves, np.log(n_docs / np.maximum(counts, 1)), 0.0)

    # ---- use -----------------------------------------------------------------------------------------
    def words(self, descriptors: np.ndarray) -> np.ndarray:
        """Leaf node id of each descriptor (descending by the closest child at each level)."""
        if len(descriptors) == 0:
            return np.zeros(0, int)
        return vocabulary_words_kernel(
            np.ascontiguousarray(descriptors, np.uint8),
            np.ascontiguousarray(self.desc, np.uint8),
            self._child_start,
            self._child_ids,
            np.ascontiguousarray(self.is_leaf, np.bool_),
        )

    def transform(self, descriptors: np.ndarray) -> dict[int, float]:
        """L1-normalised TF-IDF bag-of-words vector."""
        if len(descriptors) == 0:
            return {}
        w, counts = np.unique(self.words(descriptors), return_counts=True)
        values = counts / len(descriptors) * self.weight[w]
        total = values.sum()
        return {int(a): float(b / total) for a, b in zip(w, values, strict=True) if b > 0} if total > 0 else {}

    @staticmethod
    def score(a: dict[int, float], b: dict[int, float]) -> float:
        """DBoW2's L1 score in [0, 1]: 1 - |a - b|_1 / 2."""
        return Vocabulary.score_vectors(Vocabulary.as_vector(a), Vocabulary.as_vector(b))

    @staticmethod
    def as_vector(bow: dict[int, float]) -> tuple[np.ndarray, np.ndarray]:
        """A bag of words as (word ids ascending, weights): scored against many without dict lookups."""
        ids = np.fromiter(bow.keys(), np.int64, len(bow))
        weights = np.fromiter(bow.values(), np.float64, len(bow))
        order = np.argsort(ids)
        return ids[order], weights[order]

    @staticmethod
    def score_vectors(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> float:
        """:meth:`score` of two :meth:`as_vector` forms."""
        if not len(a[0]) or not len(b[0]):
            return 0.0
        _, ia, ib = np.intersect1d(a[0], b[0], assume_unique=True, return_indices=True)
        va, vb = a[1][ia], b[1][ib]
        return float((np.abs(va) + np.abs(vb) - np.abs(va - vb)).sum() / 2)

    # ---- files ---------------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        lines = [f"{self.k} {self.levels} 0 0"]
        for node in range(1, len(self.parent)):
            bytes_ = " ".join(str(int(b)) for b in self.desc[node])
            lines.append(f"{self.parent[node]} {int(self.is_leaf[node])} {bytes_} {self.weight[node]:.6f}")
        return atomic_write_text(path, "\n".join(lines))

    @classmethod
    def load(cls, path: str | Path) -> Vocabulary:
        path = Path(path)
        if not path.is_file():
            raise DataError(f"vocabulary {path} not found; build one with `safenav slam vocab --out {path}`")
        rows = path.read_text().splitlines()
        try:
            k, levels, scoring, weighting = (int(v) for v in rows[0].split())
            if (scoring, weighting) != (0, 0):
                raise DataError(f"{path}: only L1 scoring with TF-IDF weighting (0 0) is supported")
            parent, is_leaf, desc, weight = [0], [False], [np.zeros(32, np.uint8)], [0.0]
            for row in rows[1:]:
                v = row.split()
                parent.append(int(v[0]))
                is_leaf.append(v[1] == "1")
                desc.append(np.array([int(b) for b in v[2:34]], np.uint8))
                weight.append(float(v[34]))
        except (ValueError, IndexError) as exc:
            raise DataError(f"{path}: not a DBoW2 text vocabulary ({exc})") from exc
        return cls(k, levels, np.array(parent), np.array(is_leaf), np.array(desc, np.uint8), np.array(weight))


def _kmajority(data: np.ndarray, k: int, rng: np.random.Generator, iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """k-majority clustering with k-means++ seeding; returns (centres, labels)."""
    n = len(data)
    k = min(k, n)
    centres = [data[rng.integers(n)]]
    dist = hamming_matrix(data, centres[0][None])[:, 0].astype(float)
    for _ in range(1, k):
        p = dist**2
        if p.sum() == 0:
            break
        centres.append(data[rng.choice(n, p=p / p.sum())])
        dist = np.minimum(dist, hamming_matrix(data, centres[-1][None])[:, 0])
    centres = np.array(centres, np.uint8)
    bits = np.unpackbits(data, axis=1)
    labels = np.zeros(n, int)
    for it in range(iterations):
        new = np.argmin(hamming_matrix(data, centres), axis=1)
        if it > 0 and np.array_equal(new, labels):
            break
        labels = new
        for c in range(len(centres)):
            members = bits[labels == c]
            if len(members):
                centres[c] = np.packbits(members.mean(axis=0) >= 0.5)
    keep = [c for c in range(len(centres)) if (labels == c).any()]
    remap = {c: i for i, c in enumerate(keep)}
    return centres[keep], np.array([remap[c] for c in labels])


__all__ = ["DEFAULT_VOCABULARY", "Vocabulary"]
