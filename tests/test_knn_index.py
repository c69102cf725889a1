"""The FAISS index behind EmbeddingLibrary: same top-k as exact search (flat) or close to it (IVF), saved and
reloaded with the checkpoint's preprocessor without rebuilding, refused for another library."""

import numpy as np
import pytest
import torch

from lerobot_vip.configuration_vip import ViPConfig
from lerobot_vip.embedding_library import EmbeddingLibrary
from lerobot_vip.knn_index import FaissIndex, resolve_index_kind
from lerobot_vip.processor_vip import ViPPromptRetrievalStep


def clustered(n: int, dim: int = 32, clusters: int = 60, seed: int = 0) -> torch.Tensor:
    """(n, dim) embeddings in tight clusters around random centres, like a play library's (many episodes
    doing nearly the same thing), not isotropic noise (on which no index beats a scan)."""
    g = torch.Generator().manual_seed(seed)
    centres = torch.randn(clusters, dim, generator=g)
    which = torch.randint(0, clusters, (n,), generator=g)
    return centres[which] + 0.35 * torch.randn(n, dim, generator=g)


def recall(found: torch.Tensor, exact: torch.Tensor) -> float:
    return float(
        np.mean(
            [len(np.intersect1d(f.numpy(), e.numpy())) / e.numel() for f, e in zip(found, exact, strict=True)]
        )
    )


def test_flat_index_returns_the_exact_top_k():
    keys = clustered(3000)
    exact = EmbeddingLibrary(keys)
    flat = EmbeddingLibrary(keys, index="faiss_flat")
    queries = keys[:8] + 0.1
    e_idx, e_scores = exact.topk(queries, 30)
    f_idx, f_scores = flat.topk(queries, 30)
    assert recall(f_idx, e_idx) == 1.0
    torch.testing.assert_close(f_scores, e_scores, atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize("kind", ["faiss_ivf", "faiss_ivf_sq8"])
def test_ivf_index_reaches_the_recall_it_was_calibrated_for(kind):
    keys = clustered(20_000)
    k = 200  # 1% of the library, what retrieval asks for
    exact = EmbeddingLibrary(keys)
    approx = EmbeddingLibrary(keys, index=kind, index_k=k)
    assert approx.index.spec.nprobe < approx.index.spec.nlist  # it does not scan everything
    g = torch.Generator().manual_seed(1)
    queries = keys[torch.randint(0, len(keys), (20,), generator=g)] + 0.2 * torch.randn(
        20, keys.shape[1], generator=g
    )
    assert recall(approx.topk_set(queries, k), exact.topk_set(queries, k)) >= 0.95
    # The k-NN mean, what the policy gets, is within 1% of the exact one.
    for q in queries[:5]:
        e = exact.translate(q, k)
        assert float((approx.translate(q, k) - e).norm() / e.norm()) < 0.01


def test_auto_is_exact_for_small_libraries_and_unknown_kinds_are_refused():
    assert EmbeddingLibrary(clustered(500), index="auto").index is None
    assert resolve_index_kind("auto", 10_000_000) == "faiss_ivf"
    with pytest.raises(ValueError, match="choose one of"):
        EmbeddingLibrary(clustered(50), index="hnsw")
    with pytest.raises(ValueError, match="index='hnsw'"):
        ViPConfig(index="hnsw")


def test_index_is_saved_with_the_preprocessor_and_reloaded_without_rebuilding(monkeypatch):
    keys = clustered(12_000)
    library = EmbeddingLibrary(keys, torch.arange(len(keys)) + 5, index="faiss_ivf", index_k=120)
    step = ViPPromptRetrievalStep(embedding_dim=32, knn_k="1%", index="faiss_ivf", library=library)
    state = step.state_dict()
    assert {"library_index", "library_index_spec"} <= set(state)

    def no_rebuild(*args, **kwargs):
        raise AssertionError("the saved index was rebuilt")

    monkeypatch.setattr(FaissIndex, "build", no_rebuild)
    loaded = ViPPromptRetrievalStep(embedding_dim=32, knn_k="1%", index="faiss_ivf")
    loaded.load_state_dict(state)
    assert loaded.library.index.spec == library.index.spec
    queries = keys[:6] + 0.05
    assert torch.equal(loaded.library.topk_set(queries, 120), library.topk_set(queries, 120))


def test_a_saved_index_is_refused_for_another_library():
    library = EmbeddingLibrary(clustered(6000), index="faiss_ivf")
    state = ViPPromptRetrievalStep(embedding_dim=32, library=library).state_dict()
    state["library_embeddings"] = clustered(6000, dim=16)  # another encoder's embeddings
    step = ViPPromptRetrievalStep(embedding_dim=16)
    with pytest.raises(ValueError, match="rebuild the index"):
        step.load_state_dict(state)


@pytest.mark.parametrize("parallel", [False, True])
def test_large_k_cell_scan_returns_what_faiss_returns_for_the_same_cells(monkeypatch, parallel):
    """For k >= SCAN_MIN_K the IVF-Flat cells are scanned with BLAS instead of FAISS's heap: same cells, same
    set; also when a query's cells are split over threads (large candidate counts)."""
    import lerobot_vip.knn_index as knn_index
    from lerobot_vip.knn_index import SCAN_MIN_K

    monkeypatch.setattr(knn_index, "PARALLEL_SCAN_MIN", 1 if parallel else 10**12)
    monkeypatch.setattr(knn_index.os, "cpu_count", lambda: 3)  # three runs of cells, not a multiple of two

    keys = clustered(40_000)
    library = EmbeddingLibrary(keys, index="faiss_ivf", index_k=SCAN_MIN_K)
    queries = torch.nn.functional.normalize(keys[:4] + 0.3, dim=-1)
    idx, scores = library.index.search(queries, SCAN_MIN_K)
    faiss_scores, faiss_idx = library.index._index.search(queries.numpy(), SCAN_MIN_K)
    for mine, theirs in zip(idx, faiss_idx, strict=True):
        assert set(mine.tolist()) == set(theirs.tolist())
    assert (scores[:, :-1] >= scores[:, 1:]).all()  # best first
    np.testing.assert_allclose(scores.numpy(), faiss_scores, atol=1e-5)
