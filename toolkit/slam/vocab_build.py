"""``safenav slam vocab``: build the DBoW2 vocabulary from ORB descriptors of images."""

from __future__ import annotations

from pathlib import Path

import cv2

from toolkit.errors import DataError
from toolkit.slam.features import ORBExtractor
from toolkit.slam.tum import read_sequence
from toolkit.slam.vocabulary import Vocabulary


def build_vocabulary(
    sequences: list[str | Path], out: str | Path, k: int = 10, levels: int = 3, every: int = 1, seed: int = 0
) -> Vocabulary:
    """Cluster the ORB descriptors (the SLAM's own extractor) of every ``every``-th frame of TUM folders."""
    extractor = ORBExtractor()
    documents = []
    for seq in sequences:
        for f in read_sequence(seq)[::every]:
            bgr = cv2.imread(str(f.rgb_path), cv2.IMREAD_GRAYSCALE)
            if bgr is None:
                raise DataError(f"cannot read {f.rgb_path}")
            documents.append(extractor.detect(bgr).desc)
    if not documents:
        raise DataError("no frames found to build a vocabulary from; pass TUM folders (safenav slam sequences)")
    voc = Vocabulary.build(documents, k=k, levels=levels, seed=seed)
    voc.save(out)
    return voc
