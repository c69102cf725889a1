"""k-NN translation over the embedding library D^e (paper III-C) against brute-force references."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from lerobot_vip.embedding_library import EmbeddingLibrary, KnnK


def brute_force_translate(library: torch.Tensor, query: torch.Tensor, k: int) -> torch.Tensor:
    sims = [float(F.cosine_similarity(query, row, dim=0)) for row in library]
    order = sorted(range(len(sims)), key=lambda i: -sims[i])[:k]
    return library[order].mean(0)


@pytest.mark.parametrize("k", [1, 3, 10])
def test_translate_equals_brute_force(k):
    gen = torch.Generator().manual_seed(0)
    library = torch.randn(50, 16, generator=gen)
    query = torch.randn(16, generator=gen)
    lib = EmbeddingLibrary(library)
    torch.testing.assert_close(lib.translate(query, k), brute_force_translate(library, query, k))


def test_chunked_topk_matches_single_pass():
    gen = torch.Generator().manual_seed(1)
    lib = EmbeddingLibrary(torch.randn(1000, 8, generator=gen))
    queries = torch.randn(5, 8, generator=gen)
    idx_full, s_full = lib.topk(queries, 17)
    idx_chunk, s_chunk = lib.topk(queries, 17, chunk_size=64)
    torch.testing.assert_close(s_full, s_chunk)
    assert torch.equal(idx_full, idx_chunk)


def test_dot_similarity_uses_raw_vectors():
    library = torch.tensor([[1.0, 0.0], [10.0, 1.0]])
    query = torch.tensor([0.0, 1.0])
    assert int(EmbeddingLibrary(library, similarity="dot").topk(query, 1)[0][0]) == 1
    # cosine prefers the second too (closer angle), but the scores differ in scale
    scores = EmbeddingLibrary(library, similarity="cosine").scores(query)
    assert float(scores.max()) <= 1.0 + 1e-6


@pytest.mark.parametrize(
    ("spec", "size", "expected"),
    [
        ("1%", 1000, 10),
        ("0.5%", 1000, 5),
        ("0.01", 1000, 10),
        ("10", 1000, 10),
        (3, 1000, 3),
        ("1%", 30, 1),
        ("50", 20, 20),
    ],
)
def test_knn_k_resolution(spec, size, expected):
    assert KnnK.parse(spec).resolve(size) == expected


def test_k_larger_than_library_uses_whole_library():
    library = torch.randn(4, 3)
    lib = EmbeddingLibrary(library)
    torch.testing.assert_close(lib.translate(torch.randn(3), 100), library.mean(0))


@pytest.mark.parametrize("spec", ["0", "-1", "0%", "abc", "2.5", "150%"])
def test_invalid_k_is_rejected(spec):
    with pytest.raises(ValueError, match="knn_k"):
        KnnK.parse(spec)


def test_dimension_mismatch_names_both_sides():
    lib = EmbeddingLibrary(torch.randn(5, 8))
    with pytest.raises(ValueError, match="dimension 4 .* 8-dimensional"):
        lib.translate(torch.randn(4), 2)


def test_library_from_dataset_has_one_embedding_per_episode(tiny_dataset, pixel_encoder):
    lib = EmbeddingLibrary.from_dataset_root(tiny_dataset.root, "observation.video_embedding")
    assert len(lib) == tiny_dataset.meta.total_episodes
    assert lib.dim == pixel_encoder.embedding_dim
    first_frame_of_ep2 = tiny_dataset[int(tiny_dataset.meta.episodes[2]["dataset_from_index"])]
    np.testing.assert_allclose(
        lib.embeddings[2].numpy(), first_frame_of_ep2["observation.video_embedding"].numpy()
    )


def test_library_from_dataset_without_embedding_says_how_to_fix(tmp_path, pixel_encoder, dataset_builder):
    ds = dataset_builder(tmp_path / "plain", pixel_encoder, n_episodes=1, length=3, with_embedding=False)
    with pytest.raises(KeyError, match="embed_dataset"):
        EmbeddingLibrary.from_dataset_root(ds.root, "observation.video_embedding")
