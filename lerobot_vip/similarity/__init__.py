"""Similarity learning on human videos (paper III-D): the SupCon loss of eq. 2 and a DVD-style discriminator."""

from lerobot_vip.similarity.dvd import DVDSimilarity, sample_pairs
from lerobot_vip.similarity.supcon import supcon_loss

__all__ = ["DVDSimilarity", "sample_pairs", "supcon_loss"]
